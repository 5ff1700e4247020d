"""estimator node: ``bridge_monitor/pass`` -> MAC, mode shapes and /diagnostics (paper Steps 1-4).

Thin shell around ``bridge_monitor.assessing.assessor.Assessor``: parameters, topics and timing in, the
assessor's judged, signed record out. The pass arrives as raw CDR and is
decoded by ``bridge_monitor.msgs.pass_message`` (no rclpy message conversion of the big array).
An invalid pass publishes no MAC: an ERROR diagnostic carries the reason. A message that cannot
be used (it fails ``pass_message.validate_decoded``) is refused with one log line and an ERROR
diagnostic and the node runs on: the topic is latched, so a message that ended the node would end
every estimator started after it. ``baseline`` and ``threshold`` are read-only at run time.
"""

from __future__ import annotations

import math
import os
import sys
from collections import deque
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from bridge_monitor import safe_input
from bridge_monitor.assessing.assessor import Assessor, BridgeSetup
from bridge_monitor.assessing.route_baselines import BridgeBaselines
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import EstimatorConfig, clocks
from bridge_monitor.estimation.conditions import Conditions
from bridge_monitor.history.alarm import ALARM_WINDOW
from bridge_monitor.msgs import alarm_message, pass_message, record_message
from bridge_monitor.msgs.qos_table import PASS
from bridge_monitor.records import signing
from bridge_monitor.records.record import DEFAULT_BRIDGE_ID
from bridge_monitor.ros import estimation_params as EP
from bridge_monitor.ros import params as P
from bridge_monitor.ros.diagnostics import ERROR, OK, WARN, Diagnostics
from bridge_monitor.ros.qos import pass_qos, result_qos
from bridge_monitor.ros.runtime import run_main


def _baseline_file(path: str) -> str | None:
    """A baseline path must be a regular file of at most 16 MiB (checked before it is read: a FIFO or
    /dev/zero would block or exhaust the node); 'sine' is the built-in baseline."""
    if path == "sine":
        return None
    try:
        safe_input.check_regular_file(path, "file", safe_input.SMALL_FILE_MAX)
    except BridgeMonitorError as exc:
        return f"baseline: {exc}"
    return None


def _bridge_id(value: str) -> str | None:
    if value.strip() and value.isprintable():
        return None
    return f"bridge_id must be a non-empty printable id, got {value!r}"


def _history_file(path: str) -> str | None:
    """Empty, a PostgreSQL URL (``location.check_location``; its server is tried at start-up), or a regular file
    (or a new file in an existing directory): no FIFO or device."""
    from bridge_monitor.history.location import check_location, is_url

    if not path or is_url(path):
        return check_location(path)
    kind = safe_input.path_kind(path)
    if kind == "missing":
        parent = os.path.dirname(os.path.abspath(path))
        return None if safe_input.path_kind(parent) == "dir" else f"history: no directory {parent}"
    return None if kind == "file" else f"history {path}: not a regular file"


#: Estimation parameters that may change at run time: none, since each decides what is reported as damage and any
#: peer on the domain can call the parameter services (a change needs a restart, with its start-up log line).
RUNTIME: tuple[str, ...] = ()

SPECS = [
    # Every setting decides what is reported as damage: read-only, so no peer on the domain can hide damage
    # (threshold:=0.0, fixed_point_count, pairing), swap the method, or stall the node (baseline:=/dev/zero or a FIFO)
    # at run time. Every EstimatorConfig field (ros/estimation_params.py, from its schema).
    *EP.specs(runtime=RUNTIME),
    P.Spec("baseline", "sine", "baseline mode shapes: 'sine' or the path of a baseline JSON file "
           "(a learned baseline from 'bridge-monitor baseline build' brings its own threshold)",
           read_only=True, check=_baseline_file),
    P.Spec("bridge_id", DEFAULT_BRIDGE_ID, "bridge id of passes that name none (the route's only bridge)",
           read_only=True, check=_bridge_id),
    P.Spec("history", "", "history database to add every assessment record to: an SQLite file or a PostgreSQL "
           "URL (postgresql://user@host:port/db, shared by many writers); empty: none (docs/history.md)",
           read_only=True, check=_history_file),
    P.signing_key_spec("every assessment record (and alarm state); then passes too must be signed, by this key or "
                       "one of pass_keys"),
    P.Spec("pass_keys", Parameter.Type.STRING_ARRAY, "key files of the sync nodes whose passes are assessed "
           "(HMAC-SHA256 on bridge_monitor/pass, docs/security.md); set, or signing_key set: an unsigned or forged "
           "pass is refused, never assessed; unset with no signing_key: every pass", read_only=True,
           check=P.key_file_check("pass_keys")),
    P.Spec("route", "", "route file (YAML, docs/vehicles.md): each pass is compared with the baseline of its bridge "
           "and must give the route's modes; empty: every pass against 'baseline'", read_only=True),
    # Conditions the convoy's sensors do not measure (the speed is measured from each pass): NaN is unknown,
    # not checked against a learned baseline's conditions (estimation/conditions.py).
    P.Spec("temperature", math.nan, "bridge temperature of the passes [degC]; NaN: unknown (not checked)",
           read_only=True),
    P.Spec("truck_mass", math.nan, "mean mass of the convoy's trucks [kg]; NaN: unknown (not checked)",
           read_only=True),
    P.Spec("alarm_window", ALARM_WINDOW, "passes per bridge the alarm decides over (the most recent ones; "
           "docs/history.md)", 2, 1000, read_only=True),
]

TOPICS = """  sub bridge_monitor/pass (std_msgs/Float64MultiArray)
  pub bridge_monitor/mac (std_msgs/Float64): averaged MAC, one per valid pass
  pub bridge_monitor/mac_per_mode (std_msgs/Float64MultiArray, dim mode)
  pub bridge_monitor/mode_shapes (std_msgs/Float64MultiArray, dims mode x point, row-major)
  pub bridge_monitor/positions (std_msgs/Float64MultiArray, dim point) [m from the bridge start]
  pub bridge_monitor/assessment (sensor_msgs/JointState): the assessment record of every pass (docs/ros.md)
  pub bridge_monitor/alarm (diagnostic_msgs/DiagnosticArray): each bridge's multi-pass alarm, on a change
  pub /diagnostics (diagnostic_msgs/DiagnosticArray)"""


def _config(v: dict, baseline=None) -> EstimatorConfig:
    """The parameters' EstimatorConfig; a learned baseline's threshold replaces the threshold parameter."""
    learned = baseline is not None and baseline.threshold is not None
    return EP.config(v, **({"threshold": baseline.threshold} if learned else {}))


def _array(values, dims) -> Float64MultiArray:
    msg = Float64MultiArray(data=[float(x) for x in values])
    stride = len(msg.data)
    for label, size in dims:
        msg.layout.dim.append(MultiArrayDimension(label=label, size=size, stride=stride))
        stride = stride // size if size else 0
    return msg


class EstimatorNode(Node):
    def __init__(self):
        super().__init__("estimator")
        self.values = P.declare(self, SPECS)
        try:
            self.judges = BridgeBaselines(self.values["method"], self.values["baseline"], self.values["route"])
            self.key = signing.load_key(self.values["signing_key"]) if self.values["signing_key"] else None
            self.pass_keys = signing.Keyring([*signing.Keyring.load(self.values["pass_keys"] or []).keys.values(),
                                              *([self.key] if self.key is not None else [])])
            self.assessor = self._assessor(self.values)
        except BridgeMonitorError as exc:
            raise P.StartupError(str(exc)) from None
        P.guard(self, SPECS)  # every parameter is read-only (RUNTIME); use_sim_time is fixed too
        self.diag = Diagnostics(self)
        pass_message.warm_up()
        q = result_qos()
        self.mac_pub = self.create_publisher(Float64, "bridge_monitor/mac", q)
        self.per_mode_pub = self.create_publisher(Float64MultiArray, "bridge_monitor/mac_per_mode", q)
        self.shapes_pub = self.create_publisher(Float64MultiArray, "bridge_monitor/mode_shapes", q)
        self.pos_pub = self.create_publisher(Float64MultiArray, "bridge_monitor/positions", q)
        self.record_pub = self.create_publisher(JointState, record_message.TOPIC, q)
        self.alarm_pub = self.create_publisher(DiagnosticArray, alarm_message.TOPIC, q)
        self.history = self._open_history()
        self.alarms = {}  # bridge id -> its last AlarmChange
        self.create_subscription(Float64MultiArray, pass_message.TOPIC, self._on_pass, pass_qos(), raw=True)
        self.passes = 0
        self.invalid = 0
        self.waiting = self.diag.status("estimate", OK, "waiting for a pass", {"passes": 0})
        self.recent: deque = deque(maxlen=PASS.depth)  # the last passes' statuses, as many as the topic latches
        self.create_timer(1.0, self._report, clock=Clock(clock_type=ClockType.STEADY_TIME))
        route = self.judges.route
        against = (f"baseline {self.values['baseline']!r}" if route is None else f"route {route.name!r}: " + ", ".join(
            f"bridge {b.id} baseline {str(b.baseline) if b.baseline else 'sine'}" for b in route.bridges))
        signed = f"signed with key {self.key.key_id}" if self.key is not None else "unsigned"
        if self.pass_keys:
            signed += f"; passes only signed by key {', '.join(sorted(self.pass_keys.keys))}"
        self.get_logger().info(f"estimating with {self.config} against {against}; records {signed}; conditions "
                               f"given: temperature {self.values['temperature']} degC, truck mass "
                               f"{self.values['truck_mass']} kg (nan: unknown, not checked)")

    def _assessor(self, values: dict) -> Assessor:
        """The assessor of the parameters: each bridge's configuration (a learned baseline brings its threshold),
        baseline and modes, the signing key, the default bridge id and the conditions given."""
        setups = {key: BridgeSetup(_config(values, j.baseline), j.baseline, j.modes)
                  for key, j in self.judges.judges.items()}
        self.config = setups[None].config if None in setups else _config(values)  # no route: the one; else refusals
        given = Conditions(None, values["temperature"], values["truck_mass"])
        return Assessor(setups, self.judges.route, key=self.key, default_bridge_id=values["bridge_id"], given=given,
                        fallback=self.config)

    def _open_history(self):
        """The History (None when off); its alarm windows start from the records already stored."""
        if not self.values["history"]:
            from bridge_monitor.history import AlarmTracker, references_of

            self.tracker = AlarmTracker(references_of(*self.judges.baselines), self.values["alarm_window"])
            return None
        from bridge_monitor.history import History

        try:
            keyring = signing.Keyring([self.key] if self.key is not None else [])
            history = History(self.values["history"], self.judges.baselines, self.values["alarm_window"],
                              keyring=keyring)
        except BridgeMonitorError as exc:
            raise P.StartupError(str(exc)) from None
        self.tracker = history.tracker
        return history

    def destroy_node(self):
        if self.history is not None:
            self.history.close()
        return super().destroy_node()

    def _keep(self, pd, rec) -> None:
        """The pass's record: published, stored, and its bridge's alarm decided from it (a change logged and
        published), as a database's records decide it (``history.alarm``)."""
        self.record_pub.publish(record_message.to_cdr(rec))
        try:
            change = self.history.keep(rec) if self.history is not None else self.tracker.update(rec)
        except BridgeMonitorError as exc:  # e.g. the disk is full: report it, keep estimating
            self.get_logger().error(str(exc))
            self.diag.publish([self.diag.status("history", ERROR, str(exc)[:500], {"sequence": pd.sequence})])
            return
        if change is None:
            return
        self.alarms[change.bridge_id] = change
        self.alarm_pub.publish(alarm_message.to_cdr(self.alarms, change, self.key))
        d = change.detail
        text = (f"alarm: bridge {change.bridge_id}: {change.previous or 'none'} -> {change.state} after pass "
                f"{change.sequence} ({d['n']} valid of the last {d['n'] + d['n_invalid']} passes; {d['test']})")
        if change.state == "deviates":  # rclpy wants one severity per call site
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _report(self) -> None:
        # Repeated, oldest first: a subscriber that matched late sees the last passes too. /diagnostics is
        # VOLATILE, and a restarted estimator assesses the latched passes as soon as the sync node's publisher
        # matches, which can be before a listener in another process has matched its own publisher: their
        # statuses were lost (the restarted-estimator test once lost pass 2's).
        self.diag.publish(list(self.recent) or [self.waiting])

    def _publish_status(self, st) -> None:
        self.recent.append(st)
        self.diag.publish([st])

    def _refuse_message(self, why: str) -> None:
        """A pass message that cannot be used: one log line, an ERROR diagnostic, and carry on."""
        self.invalid += 1
        why = " ".join(why.split())[:500]  # one line, bounded: the text may come from a hostile peer
        self.get_logger().error(f"bad pass message: {why}")
        vals = {"reason": why, "passes": self.passes, "invalid_passes": self.invalid}
        self.diag.publish([self.diag.status("estimate", ERROR, f"bad pass message: {why}", vals)])

    def _on_pass(self, raw: bytes) -> None:
        try:
            pd = pass_message.from_cdr(raw, self.pass_keys)  # verified (with keys), decoded and validated completely
        except BridgeMonitorError as exc:
            self._refuse_message(str(exc))
            return
        try:  # the same assessor as assess --route and the fleet (assessing/assessor.py)
            judged = self.assessor.assess(pd)
        except Exception as exc:  # a bug must not let one (latched) message kill every estimator started
            self._refuse_message(f"pass {pd.sequence}: internal error {type(exc).__name__}: {exc}")
            return
        self.passes += 1
        a = judged.assessment
        try:
            self._keep(pd, judged.record)
        except Exception as exc:  # a bug in publishing or the alarm must not end the node (the pass is latched)
            self.get_logger().error(f"pass {pd.sequence}: record not kept: internal error {type(exc).__name__}: {exc}")
        vals: dict[str, Any] = {"sequence": pd.sequence, "vehicles": pd.vehicle_count, "passes": self.passes}
        if pd.run_id:
            vals["run_id"] = pd.run_id  # with the sequence, names the pass across sync restarts (watch)
        if not a.valid:
            self.invalid += 1
            vals |= {"state": a.state, "reason": a.reason, "invalid_passes": self.invalid}
            self.get_logger().error(f"pass {pd.sequence}: invalid: {a.reason}")
            self._publish_status(self.diag.status("estimate", ERROR, f"pass {pd.sequence} invalid: {a.reason}", vals))
            return
        assert a.mac_mean is not None, "a valid Assessment has an averaged MAC"
        shapes = [list(s) for s in a.mode_shapes]
        n_modes, n_pts = len(shapes), len(a.positions_m)
        self.per_mode_pub.publish(_array(a.mac, [("mode", len(a.mac))]))
        self.shapes_pub.publish(_array([x for s in shapes for x in s], [("mode", n_modes), ("point", n_pts)]))
        self.pos_pub.publish(_array(a.positions_m, [("point", n_pts)]))
        self.mac_pub.publish(Float64(data=float(a.mac_mean)))
        vals |= {"state": a.state, "mac_mean": float(a.mac_mean)} | clocks.diagnostic_values(a.window)
        vals |= {f"mac_mode_{k}": float(m) for k, m in enumerate(a.mac, start=1)}
        cond = a.condition_number or {}
        vals |= {
            "condition_number_max": cond.get("max"),
            "condition_number_median": cond.get("median"),
            "threshold": a.threshold,
            "baseline": a.baseline,
            "reason": a.reason or "",  # valid: empty unless outside the baseline's conditions
        }
        level = OK if a.state == "consistent" else WARN
        self.get_logger().info(f"pass {pd.sequence}: MAC {a.mac_mean:.6f} ({a.state})")
        self._publish_status(self.diag.status("estimate", level, f"pass {pd.sequence}: {a.state}", vals))


HELP = P.usage("estimator", "Estimate mode shapes and MAC from each assembled convoy crossing.", SPECS, TOPICS)


def main(argv: list[str] | None = None) -> int:
    return run_main("estimator", EstimatorNode, HELP, argv)


if __name__ == "__main__":
    sys.exit(main())
