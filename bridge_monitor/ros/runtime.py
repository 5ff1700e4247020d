"""The process runtime every executable shares: rclpy init, executor, signals, refusal, teardown.

``run_main(exe, make, help_text, argv, spin)`` is each console script's ``main``:

1. ``--help``/``-h`` before ``--ros-args``: print ``help_text``, exit 0; any other argument before
   ``--ros-args`` (``sync -p x:=1``, which rcl would let pass unread) is refused in one line, exit 2.
2. ``rclpy.init`` with the arguments (a malformed ``--ros-args`` section is refused in one line).
3. The executor: ``rclpy.experimental.EventsExecutor`` (``BRIDGE_MONITOR_EXECUTOR=single``: rclpy's
   SingleThreadedExecutor, for the benchmark's comparison).
4. Plain Python SIGINT/SIGTERM handlers that set ``Runner.stopped`` (rclpy's own handlers do not
   wake an EventsExecutor); a second signal while stopping is ignored.
5. ``make()`` builds the node, or an object holding it as ``.node``. A ``BridgeMonitorError``
   (``StartupError`` for a parameter) is one line ``<exe>: error: ...`` on stderr and exit code 2;
   the half-built node is destroyed before rclpy shuts down.
6. ``spin(built, runner)`` (default: spin until a signal) returns the exit code.
7. Teardown (destroy the node, shut the executor and rclpy down) is bounded: should DDS ever hang
   there, the threads' stacks are dumped and the process exits after ``TEARDOWN_S``.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

from bridge_monitor.errors import BridgeMonitorError

#: Longest teardown [s] before the process dumps its threads' stacks and exits (status 1). A hang
#: was seen once in a CI run after a refused start and not reproduced in 440 starts.
TEARDOWN_S = 20.0

_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: ``Runner.spin``'s slice [s]: the longest a signal waits to be seen. rclpy's EventsExecutor keeps about 24 B
#: per slice (docs/reliability.md, "Soak"): 2 MB a day at 1 s.
SLICE_S = 1.0


class StartupError(BridgeMonitorError):
    """A parameter or input that makes the node unable to start (one line, exit code 2)."""


#: Nodes whose constructor has not returned yet (``params.declare`` adds them): run_main destroys
#: them when the constructor raises, before rclpy shuts down, rather than leaving them to the
#: garbage collector at interpreter exit.
_CONSTRUCTING: list = []


def constructing(node) -> None:
    """Register a node under construction (destroyed by ``run_main`` if its constructor raises)."""
    _CONSTRUCTING.append(node)


def wants_help(argv: list[str]) -> bool:
    """--help / -h given before any --ros-args section."""
    args = argv[1:]
    if "--ros-args" in args:
        args = args[: args.index("--ros-args")]
    return "-h" in args or "--help" in args


def stray_arguments(argv: list[str]) -> list[str]:
    """Arguments before any --ros-args section (the executables take none of their own)."""
    args = argv[1:]
    return args[: args.index("--ros-args")] if "--ros-args" in args else args


class Runner:
    """Stop flag set by SIGINT/SIGTERM, and event handling that returns to Python regularly.

    ``spin_for`` returns to Python after every event, ``spin`` at least every ``slice_s``, so the
    Python signal handlers run while a node spins.
    """

    def __init__(self, executor):
        self.executor = executor
        self.stopped = False

    def stop(self, *_):
        self.stopped = True

    def spin_for(self, seconds: float) -> None:
        """Handle events for ``seconds`` (0: only what is ready): for the short waits of a pacing loop.

        ``spin_once`` in a loop, not ``spin_until_future_complete``: rclpy's EventsExecutor keeps
        about 24 bytes for good per ``spin_until_future_complete`` call (docs/reliability.md, "Soak"),
        and the simulator's pacing waits about a thousand times a second at real time."""
        if seconds <= 0:
            self.executor.spin_once(timeout_sec=0)
            return
        end = time.monotonic() + seconds
        while not self.stopped and (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=left)

    def spin(self, slice_s: float = SLICE_S) -> None:
        """Handle events until ``stopped``, in slices of ``slice_s`` inside the executor's own loop.

        ``spin_once`` per event costs more CPU per message (``bench/spin_cost.py``: 5.9 against 2.6 us
        best, 6.9 against 4.7 us median), so a node that only spins keeps ``spin_until_future_complete``:
        one call per slice, a fresh future each (a SingleThreadedExecutor leaves a done-callback on the
        future per call)."""
        from rclpy.task import Future

        while not self.stopped:
            self.executor.spin_until_future_complete(Future(), timeout_sec=slice_s)


@contextmanager
def _stderr_into(file):
    """fd 2 (where rcl's C code logs) written into ``file`` meanwhile."""
    sys.stderr.flush()
    saved = os.dup(2)
    os.dup2(file.fileno(), 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _init(argv: list[str]) -> None:
    """rclpy.init; a malformed --ros-args section is one StartupError line (rcl's log of it is dropped)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    error = None
    with tempfile.TemporaryFile() as held:
        with _stderr_into(held):
            try:
                rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
            except Exception as exc:  # rcl's RCLError
                error = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        if error is not None:
            raise StartupError(f"bad --ros-args: {error.split(', at ')[0]}")
        held.seek(0)
        sys.stderr.write(held.read().decode(errors="replace"))  # anything else rcl said at init


def _start_trace() -> None:
    from bridge_monitor.ros import memtrace

    try:
        memtrace.start_from_env()
    except ValueError as exc:
        raise StartupError(str(exc)) from None


def _executor():
    if os.environ.get("BRIDGE_MONITOR_EXECUTOR", "events") == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


@contextmanager
def _stop_on_signals(runner: Runner):
    for sig in _SIGNALS:
        signal.signal(sig, runner.stop)
    try:
        yield
    finally:
        for sig in _SIGNALS:  # already stopping: a second signal must not kill us
            signal.signal(sig, signal.SIG_IGN)


def _build(make: Callable[[], Any]):
    """``make()``, destroying the nodes of a constructor that raised."""
    built = None
    try:
        built = make()
        return built
    finally:
        unfinished, _CONSTRUCTING[:] = list(_CONSTRUCTING), []
        if built is None:
            for n in unfinished:
                try:
                    n.destroy_node()
                except Exception:  # the start-up error is what the user must see
                    pass


def node_of(built):
    """The rclpy node of what ``make()`` returned: the node itself or its ``.node``."""
    from rclpy.node import Node

    return built if isinstance(built, Node) else built.node


def _default_spin(_built, runner: Runner) -> int:
    runner.spin()
    return 0


def _teardown(node, executor) -> None:
    import rclpy

    faulthandler.dump_traceback_later(TEARDOWN_S, exit=True)
    try:
        if node is not None:
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()


def run_main(
    exe: str,
    make: Callable[[], Any],
    help_text: str | None,
    argv: list[str] | None = None,
    spin: Callable[[Any, Runner], int | None] | None = None,
) -> int:
    """The shared ``main`` (module docstring); returns the exit code."""
    argv = list(sys.argv if argv is None else argv)
    if help_text is not None and wants_help(argv):
        print(help_text)
        return 0
    stray = stray_arguments(argv)
    if help_text is not None and stray:  # e.g. `sync -p x:=1`: rcl would pass it by unread, the node run without it
        print(f"{exe}: error: unexpected argument {stray[0]!r}: parameters and remappings go after --ros-args "
              f"(e.g. {exe} --ros-args -p name:=value); --help lists the parameters", file=sys.stderr, flush=True)
        return 2
    node = executor = None
    code = 0
    try:
        if os.environ.get("BRIDGE_MONITOR_TRACEMALLOC"):  # opt-in allocation tracing (bench/soak.py --trace)
            _start_trace()
        _init(argv)
        executor = _executor()
        runner = Runner(executor)
        with _stop_on_signals(runner):
            built = _build(make)
            node = node_of(built)
            executor.add_node(node)
            code = int((spin or _default_spin)(built, runner) or 0)
    except KeyboardInterrupt:
        code = 0
    except BridgeMonitorError as exc:
        print(f"{exe}: error: {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        _teardown(node, executor)
    return code
