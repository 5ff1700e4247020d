"""The sync node for real vans, over real DDS: configured topic names and frame ids, a stamp restart
(a refused pass, a WARN diagnostic, then passes again) and stamps in epoch time (bit-identical MAC)."""

from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Float64
from support.rosproc import start, throttle, unthrottle
from support.rosutil import publish_paced, sync_follower
from support.streams import EPOCH_NS, trimmed_stream
from support.synth import synthetic_pass

from bridge_monitor.estimation import estimate
from bridge_monitor.msgs import sensors as m
from bridge_monitor.ros.diagnostics import ERROR, WARN, level_of, values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos, sensor_qos
from bridge_monitor.sync.passes import PassAssembler

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("live")]  # load-sensitive: docs/setup.md
_TYPES = {"imu": Imu, "laser": Range, "odom": Odometry}
VAN = {"imu_topic": "van_{i}/accel", "imu_frame": "imu_link"}  # a real van's names
ROOT = Path(__file__).resolve().parents[2]




def _offline(streams):
    asm = PassAssembler(4, 20.0, 30.0, frames={"imu": "imu_link"})
    outs = [o for s in streams for o in asm.feed(s)]
    return [estimate(o.pass_data).mac_mean if o.ok else o.reason for o in outs]


def test_restart_and_epoch_stamps_live(probe, graph):
    p, q = synthetic_pass(seed=31), synthetic_pass(seed=32)
    cut = trimmed_stream(p, 20 * 10**9)
    cut = cut[: len(cut) // 2]  # the first run stops mid-bridge, the second starts again at stamp 0
    streams = [cut, trimmed_stream(p, 0), trimmed_stream(q, 10 * 10**9), trimmed_stream(p, EPOCH_NS)]
    expected = _offline(streams)
    assert isinstance(expected[0], str) and "stamps restarted" in expected[0], expected
    assert expected[1] == expected[3]  # the same pass in epoch time: the same MAC, bit for bit
    macs, errors, warns = [], {}, []

    def on_diag(msg):
        for st in msg.status:
            if st.name == "sync: pass" and level_of(st) == ERROR[0]:
                errors[int(values_of(st)["sequence"])] = values_of(st)["reason"]
            elif st.name == "sync: stream" and level_of(st) == WARN[0]:
                warns.append(st.message)

    subs = [
        probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                  result_qos(reader=True)),
        probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos()),
    ]
    pubs = {}
    for i in range(1, 5):
        for kind, topic in m.vehicle_topics(i).items():
            name = VAN["imu_topic"].format(i=i) if kind == "imu" else topic
            pubs[topic] = probe.create_publisher(_TYPES[kind], "/" + name, sensor_qos("reliable"))
    follower = sync_follower(probe, pubs)
    try:
        procs = [graph.start("sync", VAN), graph.start("estimator")]
        assert probe.spin_until(lambda: all(x.get_subscription_count() for x in pubs.values()), 30, procs)
        probe.spin_until(lambda: False, 1.0)
        for s in streams:  # up to 1.5 x real time, as fast as a loaded sync node takes them
            publish_paced(probe, pubs, s, 1.5, follower=follower)
        assert probe.spin_until(lambda: len(macs) >= 3 and errors, 30, procs), (macs, errors, graph.log_text())
        assert macs == expected[1:]  # bit for bit: the epoch pass too
        assert "stamps restarted" in errors[1]
        assert warns and "stamps restarted" in warns[0]
        assert "stamps restarted" in graph.log_text()
        assert all(x.poll() is None for x in procs)
    finally:
        for x in subs:
            probe.destroy_subscription(x)
        for x in pubs.values():
            probe.destroy_publisher(x)
        follower.close()


BRIEF_TIMING = [  # IMU at 1 kHz, laser at 2 kHz 0.3 ms late, odometry at 200 Hz with +-0.2 ms jitter
    "sensors.timing.laser.rate=2000",
    "sensors.timing.laser.offset=0.0003",
    "sensors.timing.odom.rate=200",
    "sensors.timing.odom.jitter=0.0002",
]


def test_sensors_at_their_own_rates_live(probe, graph, offline):
    """The simulator emulates a real van's sensor timing; the sync node resamples the laser and the odometry
    at the IMU stamps. The MAC equals the offline core's on the same stream (bit for bit) and is within
    1e-4 of the ideal stream's (measured: 4e-7, docs/ros.md; the issue's bound is 0.002)."""
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario
    from bridge_monitor.simulation.sensor_timing import emulate, timed_stream

    _, ideal = offline("intact")
    sc = load_scenario("intact", overrides=BRIEF_TIMING)
    res = simulate(sc)
    out = PassAssembler(4, 20.0, 30.0).feed(timed_stream(emulate(res), clock=False))
    assert [o.ok for o in out] == [True]
    expected = estimate(out[0].pass_data).mac_mean
    assert abs(expected - ideal.mac_mean) < 1e-4, (expected, ideal.mac_mean)
    macs = []
    sub = probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                    result_qos(reader=True))
    try:
        procs = [graph.start("sync"), graph.start("estimator"),
                 graph.start("simulator", {"scenario": "intact", "set": BRIEF_TIMING, "rate_factor": 2.0,
                                           "min_subscribers": 1})]
        assert probe.spin_until(lambda: macs, 90, procs), graph.log_text()
        assert macs == [expected]
    finally:
        probe.destroy_subscription(sub)


def test_bag_loop_gives_a_pass_per_loop(probe, graph):
    """``bag_replay -p loop:=true``: today the second loop gave no pass (every sample 'backwards'). Now each
    loop is a restart (a WARN, no pass lost) and gives the golden MAC again."""
    import json
    import sys
    from pathlib import Path


    root = Path(__file__).resolve().parents[2]
    golden = json.loads(Path(__file__).with_name("golden.json").read_text())["intact"]["mac_mean"]
    macs, warns = [], []

    def on_diag(msg):
        warns.extend(st.message for st in msg.status if st.name == "sync: stream" and level_of(st) == WARN[0])

    subs = [
        probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                  result_qos(reader=True)),
        probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos()),
    ]
    try:
        procs = [graph.start("sync"), graph.start("estimator")]
        log = graph.tmp / "bag_replay.log"
        cmd = [sys.executable, "-m", "bridge_monitor.ros.bag_replay_node", "--ros-args", "-p",
               f"bag:={root / 'bags' / 'intact'}", "-p", "loop:=true", "-p", "rate:=2.0", "-p",
               "wait_for_subscribers:=1", "-p", "delay:=3.0"]
        procs.append(start(cmd, log))
        graph.procs.append(procs[-1])
        graph.logs.append(log)
        assert probe.spin_until(lambda: len(macs) >= 2, 120, procs), (macs, graph.tail())
        assert macs[:2] == pytest.approx([golden] * 2, abs=1e-9)
        assert warns and all("stamps restarted" in w for w in warns)
    finally:
        for x in subs:
            probe.destroy_subscription(x)


#: Each publisher at 4x real time, and its summary line: (seconds waited, most messages of a topic ahead).
_PUBLISHERS = {
    "bag_replay": ({"bag": str(ROOT / "bags" / "intact"), "rate": 4.0},
                   r"round 1 done: .*, ([0-9.]+) s of it waiting for sync, at most ([0-9]+) messages"),
    "simulator": ({"scenario": "intact", "rate_factor": 4.0, "passes": 1, "min_subscribers": 1},
                  r"pass 1 \(intact\) published: .*, ([0-9.]+) s of it waiting for sync, at most ([0-9]+) messages"),
}  # fmt: skip


@pytest.mark.parametrize("follow", [True, False], ids=["follow", "wall_time"])
@pytest.mark.parametrize("publisher", sorted(_PUBLISHERS))
def test_publisher_keeps_to_a_slow_sync_node(probe, graph, publisher, follow):
    """``bag_replay`` and the simulator follow the sync node's per-topic ``received_<kind>`` counts (``follow``,
    the default): a sync node that runs a quarter of the time (``throttle``), with 400-message queues, takes
    the stream at 4x at its own pace: the publisher waits, never runs more than ``follow_limit`` (plus what it
    publishes between two looks) messages of a topic ahead, and the pass is complete. With ``follow:=none``
    (pacing by wall time only) the queues overflow and the pass is dropped, which is what the follow prevents."""
    import re

    passes = []

    def on_diag(msg):
        for st in msg.status:
            if st.name == "sync: pass" and st.message != "waiting for a crossing":
                passes.append((level_of(st), st.message))

    sub = probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos())
    params, pattern = _PUBLISHERS[publisher]
    sync = graph.start("sync", {"queue_depth": 400, "diagnostics_period": 0.05})
    ctl = None
    limit = 100
    try:
        assert probe.spin_until(lambda: "assembling" in graph.log_text(), 30, [sync]), graph.log_text()
        ctl = throttle(sync.pid)
        graph.start(publisher, params | {"follow_limit": limit} | ({} if follow else {"follow": "none"}))
        assert probe.spin_until(lambda: passes, 90, [sync]), graph.tail()
        level, text = passes[0]
        if follow:
            done = lambda: re.search(pattern, graph.log_text())  # noqa: E731
            assert probe.spin_until(done, 60, [sync]), graph.tail()
            waited, most = float(done().group(1)), int(done().group(2))
            assert waited > 0.0 and limit < most <= limit + 128, done().group(0)  # between two looks
            assert level == 0 and "complete" in text, text
        else:  # the overflow shows as lost samples, an odometry jump or a silence, depending on what was lost
            assert level == ERROR[0] and "dropped" in text, text
    finally:
        if ctl is not None:
            unthrottle(ctl, sync.pid)
        probe.destroy_subscription(sub)
