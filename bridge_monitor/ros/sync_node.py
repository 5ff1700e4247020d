"""sync node: the convoy's sensor topics -> one ``bridge_monitor/pass`` message per crossing.

Thin shell around ``bridge_monitor.sync.passes.PassAssembler`` (one bridge: ``bridge_start``/``bridge_length``)
or ``bridge_monitor.sync.route_passes.RouteAssembler`` (``route``: one pass per crossing of each bridge), both
configured by one ``sync.config.AssemblerConfig`` built from the parameters of the same names: raw
(undeserialised) subscriptions decoded with ``bridge_monitor.msgs.sensors``, an EventsExecutor, the steady
clock as the assembler's wall clock (a vehicle is silent after ``timeout`` of stream and wall time), a
watchdog tick every 0.1 s that judges each vehicle's silence on the node's clock without waiting for a sample
(steady time; with ``use_sim_time`` the ROS clock, so a paused replay times nothing out) and a stream that
stops, and /diagnostics (per-vehicle counters; an ERROR status naming the vehicle and the
fault for every dropped crossing).
"""

from __future__ import annotations

import secrets
import sys
import time

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Float64MultiArray

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import EstimatorConfig
from bridge_monitor.estimation.synchronisation import FIT_EXTENSION_S
from bridge_monitor.msgs import pass_message
from bridge_monitor.msgs import sensors as messages
from bridge_monitor.records import signing
from bridge_monitor.ros import estimation_params as EP
from bridge_monitor.ros import params as P
from bridge_monitor.ros.diagnostics import ERROR, OK, WARN, Diagnostics
from bridge_monitor.ros.qos import SENSOR_DEPTH, MatchedSubscription, pass_qos
from bridge_monitor.ros.runtime import run_main
from bridge_monitor.sync.config import FRAMES, AssemblerConfig
from bridge_monitor.sync.passes import PassAssembler
from bridge_monitor.sync.resampling import INTERPOLATION
from bridge_monitor.sync.route_passes import RouteAssembler

CROP_MARGIN = EstimatorConfig.integration_margin_m  # the estimator's default crop beyond each bridge end [m]


def _no_slash(value: str) -> str | None:
    return f"convoy_id {value!r} must not contain '/'" if "/" in value else None


SPECS = [
    P.Spec(
        "vehicle_count", 4, "monitoring vehicles in the convoy (topics vehicle_1 .. vehicle_N)", 1, 64, read_only=True
    ),
    P.Spec("route", "", "route file (YAML, docs/vehicles.md): one pass per crossing of each of its bridges, with its "
           "id; its frame is the odometry frame. Empty: the one bridge of bridge_start/bridge_length",
           read_only=True),
    P.Spec("bridge_start", 20.0, "route position of the bridge start [m]", -1e6, 1e6, read_only=True),
    P.Spec("bridge_length", 30.0, "bridge span [m]", 0.001, 1e4, read_only=True),
    P.Spec(
        "margin",
        CROP_MARGIN,
        "window beyond each bridge end [m]; >= integration_margin_m, the estimator's own crop (margin / speed: "
        "the MAC latency)",
        0.0,
        100.0,
        read_only=True,
    ),
    P.Spec(
        "extension",
        FIT_EXTENSION_S,
        "window widened by this many seconds before the entry, and after the exit for vehicles whose counts "
        "need the set-membership position fit (a varying speed) [s]; >= the estimator's position-fit extension",
        0.0,
        60.0,
        read_only=True,
    ),
    P.Spec(
        "timeout",
        1.0,
        "a vehicle silent this long is reported [s]: in stream time, and on the node's clock while the others "
        "are heard (looked at every 0.1 s, no sample needed; with use_sim_time the ROS clock); the pass is dropped "
        "when its samples come with such a gap, or after max(5 s, this) unheard (they may be on their way); "
        "the whole stream: max(5 s, this) of wall time",
        0.001,
        3600.0,
    ),
    P.Spec("max_odom_step", 0.5, "largest odometry step between samples before it counts as a jump [m]", 0.0001, 100.0,
           read_only=True),  # a peer could otherwise switch jump detection off
    P.Spec("diagnostics_period", 1.0, "period of the per-vehicle /diagnostics report [s]", 0.05, 60.0, read_only=True),
    P.Spec(
        "stamp_jump",
        1.0,
        "a stamp this far behind or ahead of its channel's newest is held: 4 such in order are a new stream "
        "time (behind: a restart, which drops the open pass; ahead: a pause), one alone is refused [s]",
        0.001,
        3600.0,
        read_only=True,
    ),
    P.Spec(
        "max_gap",
        0.02,
        "largest interval between two laser or odometry samples that are interpolated at an IMU stamp [s]",
        0.0001,
        10.0,
        read_only=True,
    ),
    P.Spec("laser_interpolation", "cubic", "laser range at the IMU stamps: cubic (4 samples, Lagrange) or linear",
           choices=INTERPOLATION, read_only=True),
    P.Spec("buffer", 10.0, "stream time buffered per channel while waiting for the others, and rows of a vehicle's "
           "next crossing held while the last one waits for a lagging topic [s]", 0.1, 600.0, read_only=True),
    P.Spec("max_rate", 5000.0, "most samples per channel in one second of stream time; the rest of that second "
           "is dropped (counted as flood, the pass refused) [Hz]", 1.0, 1e6, read_only=True),
    P.Spec("max_window", 120.0, "longest crossing window in stream time; a longer one is refused (the convoy "
           "stopped on the bridge) [s]", 1.0, 86400.0, read_only=True),
    P.Spec("queue_depth", SENSOR_DEPTH, "KEEP_LAST depth of each sensor subscription (messages DDS holds for "
           "this node while it is busy)", 1, 1_000_000, read_only=True),
    P.Spec("convoy_id", "", "when set, every frame id must start with '<convoy_id>/'; other convoys' samples are "
           "counted as foreign", read_only=True, check=_no_slash),
    *P.sensor_topic_specs(),
    P.Spec("imu_frame", FRAMES["imu"], "frame_id of vehicle {i}'s IMU", read_only=True,
           check=P.name_template("imu_frame")),
    P.Spec("laser_frame", FRAMES["laser"], "frame_id of vehicle {i}'s laser", read_only=True,
           check=P.name_template("laser_frame")),
    P.Spec("odom_frame", FRAMES["odom"], "frame_id of the odometry (the route frame)", read_only=True,
           check=P.name_template("odom_frame")),
    P.Spec("base_frame", FRAMES["child"], "odometry child_frame_id of vehicle {i}", read_only=True,
           check=P.name_template("base_frame")),
    P.qos_spec(subscriber=True),
    P.signing_key_spec("every pass message (the estimator's signing_key or pass_keys must hold it)"),
    # The estimator's parameters (one shared block, config/estimation.yaml): the same values decide where the
    # estimator crops and which exit tail it fits, so the window ends where the estimator needs it to.
    *EP.specs(used=EP.CROP_FIELDS),
]

WATCHDOG_PERIOD = 0.1  # s of wall time
QOS_MATCH_PERIOD = 0.5  # s of wall time between looks at the sensor topics' publishers (qos:=auto)
STREAM_TIMEOUT = 5.0  # s of wall time without any message before an open pass is dropped
STALL_TICKS = 5  # watchdog ticks late at once: this node stalled

TOPICS = """  sub vehicle_<i>/imu (sensor_msgs/Imu), vehicle_<i>/laser (sensor_msgs/Range),
      vehicle_<i>/odom (nav_msgs/Odometry) for i = 1..vehicle_count (names: *_topic parameters)
  pub bridge_monitor/pass (std_msgs/Float64MultiArray, layout in bridge_monitor.msgs.pass_message)
  pub /diagnostics (diagnostic_msgs/DiagnosticArray)"""


class SyncNode(Node):
    def __init__(self):
        super().__init__("sync")
        v = P.declare(self, SPECS)
        # The parameters of SPECS map onto the assembler's config by name (AssemblerConfig.from_params).
        config = AssemblerConfig.from_params(v, estimator_config=EP.config(v),
                                             run_id=secrets.token_hex(8))  # (run_id, sequence) names a pass
        self.asm = _assembler(v, config, wall_clock=time.monotonic_ns)
        self.run_id = self.asm.run_id
        self.key = signing.load_key(v["signing_key"]) if v["signing_key"] else None
        P.guard(self, SPECS, self._apply)
        self.diag = Diagnostics(self)
        pass_message.warm_up()
        self.pass_pub = self.create_publisher(Float64MultiArray, pass_message.TOPIC, pass_qos())
        self.decode_errors = 0
        self.rx_count = self.rx_at_tick = self.idle_ticks = 0
        # messages taken from DDS per vehicle and topic (``received_<kind>`` in the vehicle status): a replay that
        # follows this node (bag_replay ``follow``) keeps each topic's queue from overflowing with them
        self.taken = [dict.fromkeys(("imu", "laser", "odom"), 0) for _ in range(self.asm.vehicle_count)]
        self.last_outcome = None
        self.last_notice = None
        self.qos_problem: dict[int, str] = {}  # vehicle -> the last incompatible-QoS report
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.silent: dict[int, int] = {}  # vehicle -> silence [ns] on the node's clock, beyond timeout
        self.tick_steady = time.monotonic_ns()
        self.tick_clock: int | None = None
        self.tick_from_clock = False
        self.subs = [
            MatchedSubscription(self, typ, v[f"{k}_topic"].format(i=i), self._cb(i, k), v["qos"], v["queue_depth"],
                                on_incompatible=self._qos_report(i))
            for i in range(1, self.asm.vehicle_count + 1) for k, typ in (("imu", Imu), ("laser", Range),
                                                                         ("odom", Odometry))
        ]
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog, clock=steady)
        if v["qos"] == "auto":
            self.create_timer(QOS_MATCH_PERIOD, self._match_qos, clock=steady)
        self.create_timer(v["diagnostics_period"], self._report, clock=steady)
        self.get_logger().info(
            f"assembling crossings of {self.asm.vehicle_count} vehicles over {_bridges_text(self.asm)} "
            f"(margin {self.asm.margin} m, qos {v['qos']}, run {self.run_id}; estimator crop "
            f"{v['integration_margin_m']} m, knots {v['knot_spacing_s']} s, position fit {v['position_method']})"
        )

    def _apply(self, changes: dict) -> None:
        """``timeout``, the one parameter that changes at run time (it decides when a vehicle is silent, not a
        result): the assembler gets a new config, which every part reads from then on, and the change is a WARN
        in /diagnostics (and the log)."""
        if "timeout" in changes:
            old = self.asm.config.timeout
            self.asm.reconfigure(timeout=changes["timeout"])
            text = f"timeout set to {changes['timeout']:g} s at run time (was {old:g} s)"
            self.diag.publish([self.diag.status("parameters", WARN, text, {"timeout": changes["timeout"],
                                                                           "previous": old})])

    def _match_qos(self) -> None:
        for sub in self.subs:
            sub.match()

    def _qos_report(self, i: int):
        def report(text: str) -> None:
            self.qos_problem[i] = text
            self.get_logger().error(text, throttle_duration_sec=5.0)

        return report

    def _cb(self, i: int, kind: str):
        asm = self.asm
        add = {"imu": asm.add_imu, "laser": asm.add_range, "odom": asm.add_odom}[kind]
        dec = {"imu": messages.decode_imu, "laser": messages.decode_range, "odom": messages.decode_odom}[kind]

        taken = self.taken[i - 1]

        def callback(data: bytes) -> None:
            self.rx_count += 1
            taken[kind] += 1
            try:
                add(i, *dec(data))
            except InputError as exc:
                self.decode_errors += 1
                self.get_logger().warning(f"vehicle_{i}/{kind}: {exc}", throttle_duration_sec=5.0)
                return
            if asm.notices:
                self._notify(asm.pop_notices())
            if asm.outcomes:
                self._emit(asm.pop_outcomes())

        return callback

    def _emit(self, outcomes) -> None:
        for o in outcomes:
            self.last_outcome = o
            if o.ok:
                self.pass_pub.publish(pass_message.to_cdr(o.pass_data, self.key))
                self.get_logger().info(f"{o.name}: complete, published")
                st = self.diag.status("pass", OK, f"{o.name} complete", self._pass_values(o))
            else:
                self.get_logger().error(f"{o.name} dropped: {o.reason}")
                st = self.diag.status("pass", ERROR, f"{o.name} dropped: {o.reason}", self._pass_values(o))
            self.diag.publish([st])

    def _notify(self, notices: list[str]) -> None:
        for text in notices:
            self.get_logger().warning(text)
        self.last_notice = notices[-1]
        self.diag.publish([self._stream_status()])

    def _stream_status(self):
        restarts = sum(s.restarts for s in self.asm.stats())
        if self.last_notice is None:
            return self.diag.status("stream", OK, "no restart", {"restarts": 0})
        return self.diag.status("stream", WARN, self.last_notice, {"restarts": restarts, "reason": self.last_notice})

    def _pass_values(self, o) -> dict:
        vals = {"sequence": o.sequence, "passes_ok": self.asm.passes_ok, "passes_dropped": self.asm.passes_dropped}
        if o.run_id:
            vals["run_id"] = o.run_id
        if o.bridge_id:
            vals["bridge_id"] = o.bridge_id
        if not o.ok:
            vals["vehicle"] = f"vehicle_{o.vehicle}"
            vals["reason"] = o.reason
        return vals

    def _clock_ns(self) -> tuple[int, bool]:
        """(the node's clock for silence [ns], whether it is /clock): steady time, or with use_sim_time the ROS
        clock (steady time until the first /clock message, so that a stream without /clock still expires)."""
        now = self.get_clock().now().nanoseconds if self.sim_time else 0
        return (now, True) if now > 0 else (time.monotonic_ns(), False)

    def _watchdog(self) -> None:
        steady = time.monotonic_ns()
        if steady - self.tick_steady > STALL_TICKS * WATCHDOG_PERIOD * 1e9:
            # this node stalled: what it did not see is no vehicle's silence, nor the time its backlog takes
            self.asm.restart_silence(steady - self.tick_steady)
        self.tick_steady = steady
        now, from_clock = self._clock_ns()
        if from_clock != self.tick_from_clock:  # /clock began (or stopped being): another time line
            self.tick_from_clock = from_clock
            self.asm.restart_silence()
            self.tick_clock = None
        if now == self.tick_clock:
            return  # the sim clock stands still (a paused replay): no time passes for silence or the stream
        self.tick_clock = now
        silent = dict(self.asm.tick(now))
        changed = silent.keys() != self.silent.keys()
        self.silent = silent
        if changed:
            self._report()  # a vehicle fell silent or spoke again: said at once, not at the next period
        if self.asm.outcomes:
            self._emit(self.asm.pop_outcomes())
        # The stream: counted in ticks with no message in between, so that a process stall (ticks and a
        # backlog of messages queued together) does not look like a stopped stream.
        if self.rx_count != self.rx_at_tick or not self.asm.pass_open:
            self.rx_at_tick = self.rx_count
            self.idle_ticks = 0
            return
        self.idle_ticks += 1
        if self.idle_ticks * WATCHDOG_PERIOD >= max(STREAM_TIMEOUT, self.asm.config.timeout):
            self.asm.expire()
            self._emit(self.asm.pop_outcomes())

    def _report(self) -> None:
        statuses = []
        for i, s in enumerate(self.asm.stats(), start=1):
            vals = s.as_dict() | {f"received_{k}": n for k, n in self.taken[i - 1].items()}
            bad = s.faulty
            level = OK if bad == 0 else WARN
            msg = "ok" if bad == 0 else f"{s.lost} lost, {s.late} late, {s.flood} flood, {bad} faulty samples so far"
            if i in self.qos_problem:  # a publisher this node receives nothing from
                level, msg = ERROR, self.qos_problem[i]
                vals = {**vals, "qos": self.qos_problem[i]}
            elif i in self.silent:
                quiet = self.silent[i] / 1e9
                msg = f"silent: nothing received for {quiet:.1f} s (timeout {self.asm.config.timeout:g} s)"
                level = ERROR
                vals = {**vals, "silent_s": f"{quiet:.3f}"}
            statuses.append(self.diag.status(f"vehicle_{i}", level, msg, vals))
        o = self.last_outcome
        if o is None:
            statuses.append(
                self.diag.status(
                    "pass",
                    OK,
                    "waiting for a crossing",
                    {"passes_ok": 0, "passes_dropped": 0, "pass_open": self.asm.pass_open},
                )
            )
        else:
            level = OK if o.ok else ERROR
            text = f"{o.name} complete" if o.ok else f"{o.name} dropped: {o.reason}"
            statuses.append(self.diag.status("pass", level, text, self._pass_values(o)))
        statuses.append(self._stream_status())
        self.diag.publish(statuses)


def _assembler(v: dict, config: AssemblerConfig, wall_clock):
    """The parameters' assembler: a RouteAssembler for a ``route`` file, else today's one-bridge PassAssembler."""
    if not v["route"]:
        return PassAssembler(config, wall_clock=wall_clock)
    defaults = {s.name: s.default for s in SPECS}
    if (v["bridge_start"], v["bridge_length"]) != (defaults["bridge_start"], defaults["bridge_length"]):
        raise InputError("give either route or bridge_start/bridge_length, not both (the route places the bridges)")
    from bridge_monitor.route import load_route  # the YAML loader only when a route is given

    route = load_route(v["route"])
    if v["odom_frame"] not in (FRAMES["odom"], route.frame):
        raise InputError(f"odom_frame {v['odom_frame']!r} differs from the route's frame {route.frame!r} "
                         f"(with a route, its frame is the odometry frame)")
    return RouteAssembler(config.vehicle_count, route, config=config, wall_clock=wall_clock)


def _bridges_text(asm) -> str:
    if isinstance(asm, PassAssembler):
        return f"[{asm.bridge_start}, {asm.bridge_start + asm.bridge_length}] m"
    return f"route {asm.route.name!r}: " + ", ".join(f"{b.id} [{b.start}, {b.end}] m" for b in asm.route.bridges)


HELP = P.usage("sync", "Assemble complete convoy crossings from the vehicles' sensor topics.", SPECS, TOPICS)


def main(argv: list[str] | None = None) -> int:
    return run_main("sync", SyncNode, HELP, argv)


if __name__ == "__main__":
    sys.exit(main())
