"""Declared parameters with descriptors, start-up validation and runtime set-parameter checks.

A node lists its parameters as ``Spec`` rows; ``declare`` declares them with a
ParameterDescriptor (description, Integer/FloatingPointRange, read_only) and checks the
start-up values, raising ``StartupError`` with a one-line message. ``guard`` installs a
set-parameters callback that refuses invalid values with a reason. ``run_main`` is the common
``main()``: --help, rclpy init, one-line errors with exit code 2, clean SIGINT/SIGTERM.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from bridge_monitor.errors import BridgeMonitorError

QOS_CHOICES = ("reliable", "sensor_data")


class StartupError(BridgeMonitorError):
    """A parameter or input that makes the node unable to start (one line, exit code 2)."""


@dataclass(frozen=True)
class Spec:
    name: str
    default: Any
    description: str
    lo: float | int | None = None
    hi: float | int | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None  # returns a reason when the value is bad

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        if self.lo is not None and isinstance(self.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        elif self.lo is not None and isinstance(self.default, int) and not isinstance(self.default, bool):
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=1)]
        return d

    def problem(self, value) -> str | None:
        """Checks beyond the descriptor's type and range (which rclpy enforces itself)."""
        if self.choices and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}"
        if self.lo is not None and not (self.lo <= value <= self.hi):
            return f"{self.name} must lie in [{self.lo}, {self.hi}], got {value!r}"
        return self.check(value) if self.check else None


def qos_spec() -> Spec:
    return Spec(
        "qos",
        "reliable",
        "sensor topics' QoS: reliable (default) or sensor_data (best effort)",
        choices=QOS_CHOICES,
        read_only=True,
    )


#: Nodes whose parameters were declared by a constructor that has not returned yet (run_main destroys
#: them when the constructor raises, before rclpy shuts down, rather than leaving them to the garbage
#: collector at interpreter exit).
_UNDER_CONSTRUCTION: list = []


def declare(node, specs: list[Spec]) -> dict[str, Any]:
    """Declare every parameter and return the start-up values; StartupError when one is bad."""
    _UNDER_CONSTRUCTION.append(node)
    values = {}
    for s in specs:
        try:
            p = node.declare_parameter(s.name, s.default, s.descriptor())
        except Exception as exc:  # rclpy's InvalidParameterValue/Type exceptions carry the reason
            raise StartupError(f"parameter {s.name}: {_reason(exc, s.name)}") from None
        why = s.problem(p.value)
        if why:
            raise StartupError(f"parameter {why}")
        values[s.name] = p.value
    return values


def guard(node, specs: list[Spec], apply: Callable[[dict[str, Any]], str | None] | None = None) -> None:
    """Refuse invalid runtime changes; ``apply(changes)`` may refuse too (returns a reason)."""
    by_name = {s.name: s for s in specs}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        changes = {}
        for p in params:
            s = by_name.get(p.name)
            if s is None:
                continue  # use_sim_time and other rclpy parameters
            why = s.problem(p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
            changes[p.name] = p.value
        if changes and apply is not None:
            why = apply(changes)
            if why:
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def _reason(exc: BaseException, name: str) -> str:
    text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    text = text.split("Reason: ", 1)[-1]
    return text.removesuffix(f": {name}")


def wants_help(argv: list[str]) -> bool:
    """--help / -h given before any --ros-args section."""
    args = argv[1:]
    if "--ros-args" in args:
        args = args[: args.index("--ros-args")]
    return "-h" in args or "--help" in args


def usage(exe: str, summary: str, specs: list[Spec], topics: str) -> str:
    lines = [
        f"usage: {exe} [--ros-args [-r __ns:=/NAMESPACE] [-p NAME:=VALUE ...] [--params-file FILE]]",
        "",
        summary,
        "",
        "topics:",
        topics,
        "",
        "parameters:",
    ]
    for s in specs:
        extra = ""
        if s.choices:
            extra = f" ({'|'.join(s.choices)})"
        elif s.lo is not None:
            extra = f" [{s.lo}, {s.hi}]"
        ro = ", read-only" if s.read_only else ""
        default = "unset" if isinstance(s.default, Parameter.Type) else repr(s.default)
        lines.append(f"  {s.name} (default {default}{extra}{ro}): {s.description}")
    lines.append("  use_sim_time (default False): follow /clock")
    return "\n".join(lines)


class Runner:
    """Stop flag set by SIGINT/SIGTERM, and event handling that returns to Python regularly.

    rclpy's own signal handlers do not wake an EventsExecutor here, so the nodes install plain
    Python handlers and spin in slices of ``slice_s`` (events are handled in C++ meanwhile).
    """

    def __init__(self, executor):
        from rclpy.task import Future

        self.executor = executor
        self.stopped = False
        self._never = Future()

    def stop(self, *_):
        self.stopped = True

    def spin_for(self, seconds: float) -> None:
        """Handle events for ``seconds`` (0: only what is ready)."""
        if seconds <= 0:
            self.executor.spin_once(timeout_sec=0)
        else:
            self.executor.spin_until_future_complete(self._never, timeout_sec=seconds)

    def spin(self, slice_s: float = 0.25) -> None:
        while not self.stopped:
            self.spin_for(slice_s)


def run_main(exe: str, make_node: Callable[[], Any], help_text: str, argv: list[str] | None = None, spin=None) -> int:
    """Shared ``main``: --help, init, build the node, spin (EventsExecutor), clean shutdown.

    ``make_node()`` raises StartupError/BridgeMonitorError for bad parameters or inputs: one
    line on stderr, exit code 2. SIGINT and SIGTERM end the spin: exit 0.
    ``spin(node, runner)`` replaces the default ``runner.spin()`` and returns the exit code.
    """
    import faulthandler
    import signal

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(help_text)
        return 0
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    # BRIDGE_MONITOR_EXECUTOR=single: rclpy's default executor, for the benchmark's comparison
    if os.environ.get("BRIDGE_MONITOR_EXECUTOR", "events") == "single":
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
    else:
        executor = EventsExecutor()
    runner = Runner(executor)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, runner.stop)
    node = None
    code = 0
    try:
        try:
            node = make_node()
        finally:
            unfinished, _UNDER_CONSTRUCTION[:] = list(_UNDER_CONSTRUCTION), []
            if node is None:  # the constructor raised: destroy its node now, not at exit after rclpy's shutdown
                for n in unfinished:
                    try:
                        n.destroy_node()
                    except Exception:  # the start-up error is what the user must see
                        pass
        executor.add_node(node)
        if spin is None:
            runner.spin()
        else:
            code = int(spin(node, runner) or 0)
    except KeyboardInterrupt:
        code = 0
    except BridgeMonitorError as exc:
        print(f"{exe}: error: {exc}", file=sys.stderr, flush=True)
        code = 2
        # A refused start has nothing to save: should DDS teardown ever hang (seen once in a CI run, not
        # reproduced in 440 starts), dump the threads' stacks and exit after 20 s rather than never.
        faulthandler.dump_traceback_later(20, exit=True)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # already stopping: a second signal must not kill us
            signal.signal(sig, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return code
