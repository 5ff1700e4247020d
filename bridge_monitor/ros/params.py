"""Declared parameters: descriptors, start-up checks, runtime set-parameter checks, usage text.

A node lists its parameters as ``Spec`` rows; ``declare`` declares them with a
ParameterDescriptor (description, Integer/FloatingPointRange, read_only), checks the start-up
values and refuses parameters given to the node that it does not declare (a typo such as
``bridge_lenght``), raising ``StartupError`` with a one-line message. ``guard`` installs a
set-parameters callback that refuses invalid values with a reason. The process around the node
(init, executor, signals, exit codes) is ``bridge_monitor.ros.runtime``.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from bridge_monitor.config_schema import deprecation
from bridge_monitor.ros.runtime import StartupError, constructing

__all__ = ["QOS_CHOICES", "SUBSCRIBER_QOS_CHOICES", "Spec", "StartupError", "declare", "guard", "key_file_check",
           "qos_spec", "signing_key_spec", "unknown_parameters", "usage"]

QOS_CHOICES = ("reliable", "sensor_data")
#: Subscribers also take ``auto``: reliable, or best effort where a publisher offers only that
#: (qos.MatchedSubscription).
SUBSCRIBER_QOS_CHOICES = ("auto", *QOS_CHOICES)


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
    old_names: tuple[str, ...] = ()  # former names, taken at start-up with a deprecation warning

    def __post_init__(self):
        if (self.lo is None) != (self.hi is None):
            raise ValueError(f"parameter spec {self.name}: give both lo and hi, or neither")

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        if self.lo is not None and self.hi is not None and isinstance(self.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        elif self.lo is not None and self.hi is not None and isinstance(self.default, int) \
                and not isinstance(self.default, bool):
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=1)]
        return d

    def problem(self, value) -> str | None:
        """Checks beyond the descriptor's type and range (which rclpy enforces itself)."""
        if self.choices and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}"
        if self.lo is not None and self.hi is not None and not (self.lo <= value <= self.hi):
            return f"{self.name} must lie in [{self.lo}, {self.hi}], got {value!r}"
        why = self.check(value) if self.check else None
        return why if not why or why.startswith(self.name) else f"{self.name}: {why}"  # the line names the parameter


def qos_spec(subscriber: bool = False) -> Spec:
    """The ``qos`` parameter of the sensor topics. A subscriber's default is ``auto``: reliable, turned best effort
    on a topic whose publisher offers only best effort (real IMU and laser drivers publish with sensor-data QoS,
    which a reliable subscription never receives from)."""
    if subscriber:
        return Spec("qos", "auto", "sensor subscriptions' QoS: auto (default: reliable, best effort on a topic whose "
                    "publisher offers only best effort), reliable, or sensor_data (best effort)",
                    choices=SUBSCRIBER_QOS_CHOICES, read_only=True)
    return Spec(
        "qos",
        "reliable",
        "sensor topics' QoS: reliable (default) or sensor_data (best effort)",
        choices=QOS_CHOICES,
        read_only=True,
    )


def name_template(name: str) -> Callable[[Any], str | None]:
    """Check of parameter ``name``, a topic or frame name with ``{i}`` for the vehicle number (None: good)."""

    def check(value: str) -> str | None:
        try:
            value.format(i=1)
        except (KeyError, IndexError, ValueError) as exc:
            return f"{name} {value!r} is not a name with {{i}} for the vehicle number: {exc}"
        return None if value else f"{name} must not be empty"

    return check


def sensor_topic_specs() -> list[Spec]:
    """``imu_topic``, ``laser_topic``, ``odom_topic``: vehicle {i}'s sensor topics (the sync node's and the
    recorder's, so one parameter file names them for both)."""
    return [Spec(f"{k}_topic", f"vehicle_{{i}}/{k}", f"{k} topic of vehicle {{i}} (relative names follow the "
                 "namespace)", read_only=True, check=name_template(f"{k}_topic")) for k in ("imu", "laser", "odom")]


def key_file_check(name: str) -> Callable[[Any], str | None]:
    """The check of a key-file parameter: empty, or a key file only its owner can read (docs/security.md)."""
    from bridge_monitor.errors import BridgeMonitorError
    from bridge_monitor.records import signing

    def check(path) -> str | None:
        try:
            for one in ([path] if isinstance(path, str) else list(path or [])):
                if one:
                    signing.load_key(one, name.rstrip("s").replace("_", " "))  # "signing key", "verify key", ...
        except BridgeMonitorError as exc:
            return f"{name}: {exc}"
        return None

    return check


def signing_key_spec(what: str) -> Spec:
    """``signing_key``: the key file ``what`` is signed with (HMAC-SHA256); empty: unsigned."""
    return Spec("signing_key", "", f"key file to sign {what} with (HMAC-SHA256, docs/security.md); empty: unsigned",
                read_only=True, check=key_file_check("signing_key"))


#: Parameters rclpy reads from the overrides itself, which a node need not declare.
RCLPY_PREFIXES = ("qos_overrides.",)


def declare(node, specs: list[Spec]) -> dict[str, Any]:
    """Declare every parameter and return the start-up values; StartupError when one is bad or
    when the node was given a parameter (``-p``, ``--params-file``) that is not in ``specs``."""
    constructing(node)
    given = node._parameter_overrides  # rclpy's -p/--params-file values meant for this node (no public getter)
    _rename_old(node, given, specs)
    why = unknown_parameters(given, [s.name for s in specs] + list(_declared_by_rclpy(node)), node.get_name())
    if why:
        raise StartupError(why)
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


def _rename_old(node, given: dict, specs: list[Spec]) -> None:
    """A former parameter name given to the node becomes its new name (in rclpy's overrides, from which
    ``declare_parameter`` takes start-up values), with one deprecation warning; StartupError when both are
    given."""
    for s in specs:
        for old in (o for o in s.old_names if o in given):
            if s.name in given:
                raise StartupError(f"give parameter {s.name} or its former name {old}, not both")
            given[s.name] = Parameter(s.name, value=given.pop(old).value)
            node.get_logger().warning(deprecation(old, s.name))


#: rclpy's parameters that the nodes fix at start-up: switching the time source mid-stream would re-stamp samples.
FIXED_AT_START = ("use_sim_time",)


def guard(node, specs: list[Spec], apply: Callable[[dict[str, Any]], str | None] | None = None) -> None:
    """Refuse invalid runtime changes (and any of FIXED_AT_START); ``apply(changes)`` may refuse too (returns a
    reason). Every accepted change is a warning in the log, naming the old and the new value: any peer on the
    domain can call the parameter services."""
    by_name = {s.name: s for s in specs}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        changes = {}
        for p in params:
            if p.name in FIXED_AT_START and node.has_parameter(p.name) and p.value != node.get_parameter(p.name).value:
                return SetParametersResult(successful=False, reason=f"{p.name} is fixed at start-up (restart the "
                                           "node to change it)")
            s = by_name.get(p.name)
            if s is None:
                continue  # other rclpy parameters
            why = s.problem(p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
            changes[p.name] = p.value
        if changes and apply is not None:
            why = apply(changes)
            if why:
                return SetParametersResult(successful=False, reason=why)
        for name, value in changes.items():
            node.get_logger().warning(f"parameter {name} set to {value!r} at run time (was "
                                      f"{node.get_parameter(name).value!r})")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def _declared_by_rclpy(node) -> list[str]:
    """Parameters the node's constructor declared (use_sim_time, start_type_description_service)."""
    return [name for name in ("use_sim_time", "start_type_description_service") if node.has_parameter(name)]


def unknown_parameters(given, declared: list[str], node_name: str) -> str | None:
    """One line naming every given parameter that is not declared (with the close declared name), or None."""
    unknown = sorted(n for n in given if n not in declared and not n.startswith(RCLPY_PREFIXES))
    if not unknown:
        return None
    parts = []
    for name in unknown:
        close = difflib.get_close_matches(name, declared, n=1)
        parts.append(name + (f" (did you mean {close[0]}?)" if close else ""))
    noun, it = ("parameter", "it") if len(unknown) == 1 else ("parameters", "them")
    return f"unknown {noun} {', '.join(parts)}: {node_name} does not declare {it} (--help lists its parameters)"


def _reason(exc: BaseException, name: str) -> str:
    text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    text = text.split("Reason: ", 1)[-1]
    return text.removesuffix(f": {name}")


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
