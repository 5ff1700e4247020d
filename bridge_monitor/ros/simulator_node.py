"""simulator node: simulated convoy crossings published as sensor topics and /clock.

With the ``sensors.timing.*`` scenario keys each sensor is published at its own rate, clock offset
and jitter (``sensor_timing.emulate``), as a real van's drivers would stamp them.

Each scenario in ``scenario`` (a name or path; a comma-separated list for several) is simulated
once at start-up. Passes are then published in sequence, cycling through the list (``passes``,
0 = forever): the exact CDR bytes of ``messages.sensor_stream`` (the bytes ``simulate --out``
writes to bags), stamps shifted so that every pass follows the previous one by one sample period
plus ``pause_between_passes`` of sim time. ``rate_factor`` paces stamps against the wall clock
(1 = real time, 0 = as fast as possible).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, Range

from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.msgs import sensors as messages
from bridge_monitor.ros import follow
from bridge_monitor.ros import params as P
from bridge_monitor.ros.diagnostics import OK, Diagnostics
from bridge_monitor.ros.pacing import Pacer
from bridge_monitor.ros.qos import clock_qos, sensor_qos
from bridge_monitor.ros.runtime import Runner, run_main
from bridge_monitor.simulation.sensor_timing import emulate, timed_stream
from bridge_monitor.sync.passes import crossing_bounds_ns, shift_stamps

SPECS = [
    P.Spec(
        "scenario", "intact", "scenario name or YAML path; a comma-separated list is published in turn", read_only=True
    ),
    P.Spec(
        "set", Parameter.Type.STRING_ARRAY, "scenario overrides KEY=VALUE applied to every scenario", read_only=True
    ),
    P.Spec("rate_factor", 1.0, "stamps per wall time: 1 = real time, 0 = as fast as possible (either way no faster "
           "than the followed sync node takes them: follow)", 0.0, 100.0),
    P.Spec("passes", 1, "passes to publish, cycling through the scenarios (0 = forever)", 0, 1_000_000),
    P.Spec("pause_between_passes", 0.0, "sim time between passes [s] (wall time / rate_factor)", 0.0, 3600.0),
    P.Spec(
        "min_subscribers",
        0,
        "wait until every sensor topic has this many subscribers before publishing",
        0,
        1000,
        read_only=True,
    ),
    P.qos_spec(),
    *follow.specs("publishing"),
]

TOPICS = """  pub vehicle_<i>/imu (sensor_msgs/Imu), vehicle_<i>/laser (sensor_msgs/Range),
      vehicle_<i>/odom (nav_msgs/Odometry) for every monitoring vehicle, /clock (rosgraph_msgs/Clock),
      /diagnostics (one status per published pass)
  sub /diagnostics (the followed sync node's received_<kind> counts; follow:=none: none)"""

_TYPES = {messages.IMU_TYPE: Imu, messages.RANGE_TYPE: Range, messages.ODOM_TYPE: Odometry}


def _load(names: str, overrides, notes: list | None = None):
    """[(scenario name, PassData, timed emulation)] of the comma-separated ``names``; a bad one: StartupError.

    ``notes`` collects warnings for the log (a scenario's estimation: section the nodes do not see)."""
    try:
        return _simulate_all(names, overrides, notes)
    except BridgeMonitorError as exc:
        raise P.StartupError(str(exc)) from None


def _simulate_all(names: str, overrides, notes: list | None):
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    items = [s.strip() for s in names.split(",")]
    if not all(items):
        raise P.StartupError(f"parameter scenario: empty name in {names!r}")
    runs, shapes = [], []
    for name in items:
        sc = load_scenario(name, overrides=list(overrides or []))
        changed = sc.estimator_config().changed()
        if changed and notes is not None:  # the nodes do not see it: say so rather than estimate otherwise
            given = ", ".join(f"{k}={v}" for k, v in changed.items())
            notes.append(f"scenario {sc.name}: its estimation: section ({given}) is not published; give the "
                         "sync and estimator nodes the same parameters (config/estimation.yaml)")
        res = simulate(sc)
        runs.append((sc.name, res.pass_data, emulate(res)))
        pd = res.pass_data
        shapes.append((pd.vehicle_count, pd.bridge_start, pd.bridge_length,
                       [(b["start"], b["length"]) for b in sc.road_bridges]))
    for (name, _, _), shape in zip(runs[1:], shapes[1:], strict=True):
        if shape != shapes[0]:
            raise P.StartupError(
                f"scenario {name}: convoy or bridges differ from {runs[0][0]} (one sync node "
                "assembles one convoy over one bridge or one route)"
            )
    return runs


class SimulatorNode(Node):
    runner: Runner  # the node's executor loop, set by _spin before run() publishes

    def __init__(self):
        super().__init__("simulator")
        self.values = P.declare(self, SPECS)
        notes: list[str] = []
        self.runs = _load(self.values["scenario"], self.values["set"], notes)
        P.guard(self, SPECS, self._apply)
        self.pacer = Pacer(self.values["rate_factor"])
        qos = sensor_qos(self.values["qos"])
        pd = self.runs[0][1]
        self.pubs = {}
        for i in range(1, pd.vehicle_count + 1):
            for kind, topic in messages.vehicle_topics(i).items():
                self.pubs[topic] = self.create_publisher(_TYPES[messages.MSG_TYPES[kind]], topic, qos)
        self.pubs[messages.CLOCK_TOPIC] = self.create_publisher(ClockMsg, messages.CLOCK_TOPIC, clock_qos())
        self.slot_of = follow.slots(self.pubs)
        self.follower = follow.Follower.of(self, self.values, self.slot_of)  # a sync node slower than rate_factor
        self.diag = Diagnostics(self)
        self.current = None  # status of the pass being published, repeated every second
        self.create_timer(1.0, self._report, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self.period_ns = int(
            messages.seconds_to_ns(pd.vehicles[0].stamps[1:2])[0] - messages.seconds_to_ns(pd.vehicles[0].stamps[:1])[0]
        )
        names = ", ".join(n for n, _, _ in self.runs)
        for note in notes:
            self.get_logger().warning(note)
        self.get_logger().info(
            f"simulated {names}: {pd.vehicle_count} vehicles, bridge [{pd.bridge_start}, "
            f"{pd.bridge_end}] m; rate_factor {self.pacer.rate}, passes {self.values['passes']}"
        )

    def _report(self) -> None:
        if self.current is not None:
            self.diag.publish([self.current])

    def _apply(self, changes: dict) -> None:
        if "rate_factor" in changes:
            self.pacer.set_rate(changes["rate_factor"])
        if "passes" in changes:
            self.values["passes"] = changes["passes"]
        if "pause_between_passes" in changes:
            self.values["pause_between_passes"] = changes["pause_between_passes"]

    # --- publishing (main thread; parameter services are served while it waits, through self.runner) ---
    def _wait_for_subscribers(self, ok) -> bool:
        need = self.values["min_subscribers"]
        if need <= 0:
            return True
        sensors = [p for t, p in self.pubs.items() if t != messages.CLOCK_TOPIC]
        self.get_logger().info(f"waiting for {need} subscriber(s) on every sensor topic")
        while ok():
            if all(p.get_subscription_count() >= need for p in sensors):
                return True
            self.runner.spin_for(0.05)
        return False

    def _pace(self, t: int) -> None:
        runner = self.runner
        self.pacer.wait_until_due(t, runner.spin_for, lambda: runner.stopped)  # serves parameter services

    def _pass_stream(self, k: int, cursor: int):
        """(scenario name, pass, message stream, first and last stamp) of pass ``k`` starting at ``cursor``."""
        name, base, timed = self.runs[k % len(self.runs)]
        pd = shift_stamps(base, cursor, sequence=k + 1)
        if timed is None:
            return (name, pd, messages.sensor_stream(pd, clock=True), *crossing_bounds_ns(pd))
        first, last = (cursor + b for b in timed.bounds_ns())  # each sensor at its own rate (sensors.timing.*)
        return name, pd, timed_stream(timed, cursor, clock=True), first, last

    def run(self, ok) -> int:
        """Publish the passes (``passes``; 0: without end) while ``ok()``; then let subscribers fetch the rest."""
        if not self._wait_for_subscribers(ok):
            return 0
        cursor = 0
        k = 0
        while ok() and (self.values["passes"] == 0 or k < self.values["passes"]):
            last = self._publish_pass(k, cursor, ok)
            if last is None:
                return 0
            k += 1
            pause_ns = round(self.values["pause_between_passes"] * 1e9)
            cursor = last + self.period_ns + pause_ns
            self._clock_until(last + 10_000_000, cursor, ok)
        deadline = time.monotonic() + 5.0  # let reliable subscribers fetch the last samples
        for p in self.pubs.values():
            left = deadline - time.monotonic()
            if ok() and left > 0:
                p.wait_for_all_acked(_duration(left))
        return 0

    def _clock_until(self, t: int, end: int, ok) -> None:
        clock_pub = self.pubs[messages.CLOCK_TOPIC]
        while t < end and ok():  # sim time goes on during the pause
            self._pace(t)
            clock_pub.publish(messages.encode_clock(t))
            t += 10_000_000

    def _publish_pass(self, k: int, cursor: int, ok) -> int | None:
        """Pass ``k`` published from ``cursor`` on, with its diagnostics: its last stamp [ns], None if stopped."""
        name, pd, stream, first, last = self._pass_stream(k, cursor)
        last_rec = pd.vehicles[-1]
        off = int(np.searchsorted(last_rec.distance, pd.bridge_end, side="left"))
        off_ns = int(messages.seconds_to_ns(last_rec.stamps[min(off, len(last_rec) - 1) :][:1])[0])
        off_wall = None
        bounds = {"first_stamp_ns": first, "last_stamp_ns": last}
        self.current = self.diag.status("pass", OK, f"pass {k + 1} ({name}) publishing",
                                        {"sequence": k + 1, "scenario": name} | bounds)
        self.diag.publish([self.current])
        n = 0
        w_start = time.monotonic()
        pubs, slot_of, follower = self.pubs, self.slot_of, self.follower
        sent = follower.sent if follower else [0] * (max(slot_of.values()) + 1)  # else: scratch
        if follower:
            follower.new_round()
        for t, topic, _, data in stream:
            self._pace(t)
            pubs[topic].publish(data)
            sent[slot_of.get(topic, 0)] += 1
            n += 1
            if off_wall is None and t >= off_ns:
                off_wall = time.time()
            if not n & 1023:
                if not ok():
                    return None
                if self.pacer.rate == 0 or follower:  # events (and the followed node's reports) when behind
                    self.runner.spin_for(0)
                if follower and follower.keep_up(self.runner.spin_for, lambda: not ok()):
                    self.pacer.rebase()
        dt = time.monotonic() - w_start
        rate = n / dt if dt > 0 else float("inf")
        waited = f", {follower.summary()}" if follower else ""
        self.get_logger().info(f"pass {k + 1} ({name}) published: {n} messages in {dt:.3f} s ({rate:.0f} msg/s"
                               f"{waited})")
        done = {"sequence": k + 1, "scenario": name, "messages": n, "wall_s": dt, "msg_per_s": rate} | bounds
        self.current = self.diag.status("pass", OK, f"pass {k + 1} ({name}) published",
                                        done | {"off_bridge_wall_time": off_wall or 0.0})
        self.diag.publish([self.current])
        return last


def _duration(s: float):
    from rclpy.duration import Duration

    return Duration(seconds=s)


def _spin(node: SimulatorNode, runner: Runner) -> int:
    node.runner = runner
    return node.run(lambda: not runner.stopped)


HELP = P.usage("simulator", "Publish simulated convoy crossings as the vehicles' sensor topics.", SPECS, TOPICS)


def main(argv: list[str] | None = None) -> int:
    return run_main("simulator", SimulatorNode, HELP, argv, spin=_spin)


if __name__ == "__main__":
    sys.exit(main())
