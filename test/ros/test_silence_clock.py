"""A vehicle falling silent, judged on the sync node's clock (real rclpy over DDS, the sync node in its own
process): reported within ``timeout`` + 1 s of wall time although the others' stamps advance at 0.4 x real
time (the stamp rule alone would take 2.5 s), its pass dropped after the delivery hold (5 s: its samples
could have been on their way); with ``use_sim_time`` a replay paused for 7 s (no sensor
message, no /clock) times nothing out and the pass completes."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, Range
from support.rosutil import publish_paced

from bridge_monitor.msgs import sensors as m
from bridge_monitor.ros.diagnostics import ERROR, OK, level_of, values_of
from bridge_monitor.ros.qos import clock_qos, diagnostics_qos, sensor_qos
from bridge_monitor.sync.faults import DELIVERY_HOLD_NS

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("live")]  # paced in real time: load-sensitive
_TYPES = {m.IMU_TYPE: Imu, m.RANGE_TYPE: Range, m.ODOM_TYPE: Odometry, m.CLOCK_TYPE: Clock}
TIMEOUT = 1.0


def _stream(pd, clock: bool):
    """Vehicle 1 at 12 m to vehicle 4 at 57 m (with /clock at every 10th sample time when ``clock``), and
    the stamp at which vehicle 2 is at mid-span."""
    v1, v4, v2 = pd.vehicles[0], pd.vehicles[-1], pd.vehicles[1]
    t0 = m.seconds_to_ns(v1.stamps[np.searchsorted(v1.distance, 12.0)])
    t1 = m.seconds_to_ns(v4.stamps[np.searchsorted(v4.distance, 57.0)])
    mid = int(m.seconds_to_ns(v2.stamps[np.searchsorted(v2.distance, pd.bridge_start + pd.bridge_length / 2)]))
    out = [x for x in m.sensor_stream(pd, clock=clock) if t0 <= x[0] <= t1]
    return [x for k, x in enumerate(out) if x[1] != m.CLOCK_TOPIC or x[0] // 1_000_000 % 10 == 0], mid


class _Statuses:
    def __init__(self, probe, ns):
        self.ns, self.items = ns, []  # (arrival [monotonic s], name, level, values)
        self.sub = probe.create_subscription(DiagnosticArray, "/diagnostics", self._on, diagnostics_qos())

    def _on(self, msg):
        now = time.monotonic()
        self.items += [(now, st.name, level_of(st), values_of(st)) for st in msg.status
                       if st.name.startswith(f"{self.ns}/sync: ")]

    def named(self, task, level):
        return [(t, v) for t, name, lv, v in self.items if name == f"{self.ns}/sync: {task}" and lv == level[0]]


def _publishers(probe, ns):
    pubs = {topic: probe.create_publisher(_TYPES[m.MSG_TYPES[kind]], f"/{ns}/{topic}", sensor_qos("reliable"))
            for i in range(1, 5) for kind, topic in m.vehicle_topics(i).items()}
    pubs[m.CLOCK_TOPIC] = probe.create_publisher(Clock, m.CLOCK_TOPIC, clock_qos())
    return pubs


def test_a_silent_vehicle_is_reported_within_timeout_plus_one_second_and_dropped_after_the_hold(probe, graph, offline):
    pd, _ = offline("intact")
    stream, mid = _stream(pd, clock=False)
    diag, pubs = _Statuses(probe, "wsl"), _publishers(probe, "wsl")
    procs = [graph.start("sync", {"timeout": TIMEOUT, "qos": "reliable"}, namespace="wsl")]
    assert probe.spin_until(lambda: all(p.get_subscription_count() for t, p in pubs.items()
                                         if t != m.CLOCK_TOPIC), 30, procs)
    before = [x for x in stream if x[0] <= mid]
    after = [x for x in stream if x[0] > mid and not x[1].startswith("vehicle_2/")]
    publish_paced(probe, pubs, before, pace=1.0)
    silent_from = time.monotonic()  # vehicle 2's last message was just published
    publish_paced(probe, pubs, after, pace=0.4, stop=lambda: diag.named("pass", ERROR))
    assert probe.spin_until(lambda: diag.named("pass", ERROR) and diag.named("vehicle_2", ERROR), 10, procs), (
        diag.items[-5:], graph.tail())
    at, v = diag.named("pass", ERROR)[0]
    at2, v2 = diag.named("vehicle_2", ERROR)[0]
    print(f"vehicle_2 silent: reported {at2 - silent_from:.2f} s, pass dropped {at - silent_from:.2f} s after its "
          "last message")
    assert v["vehicle"] == "vehicle_2" and v["reason"].startswith("vehicle_2: fell silent"), v
    hold = DELIVERY_HOLD_NS / 1e9
    assert hold - 0.5 < at - silent_from <= hold + 1.0, (at - silent_from, v["reason"])
    assert at2 - silent_from <= TIMEOUT + 1.0 and float(v2["silent_s"]) > TIMEOUT, (at2 - silent_from, v2)
    assert not [x for x in diag.items if x[1] in ("wsl/sync: vehicle_1", "wsl/sync: vehicle_3")
                and "silent_s" in x[3]]  # the others were heard all along


def test_a_paused_sim_time_replay_times_nothing_out(probe, graph, offline):
    pd, _ = offline("intact")
    stream, mid = _stream(pd, clock=True)
    diag, pubs = _Statuses(probe, "wsp"), _publishers(probe, "wsp")
    procs = [graph.start("sync", {"timeout": TIMEOUT, "qos": "reliable", "use_sim_time": True}, namespace="wsp")]
    assert probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 30, procs)
    publish_paced(probe, pubs, [x for x in stream if x[0] <= mid], pace=1.0)
    probe.spin_until(lambda: False, 7.0)  # paused: no message, no /clock (more than STREAM_TIMEOUT too)
    publish_paced(probe, pubs, [x for x in stream if x[0] > mid], pace=1.0)
    complete = lambda: [v for _, v in diag.named("pass", OK) if v.get("passes_ok") == "1"]  # noqa: E731
    assert probe.spin_until(lambda: complete() or diag.named("pass", ERROR), 20, procs), graph.tail()
    probe.spin_until(lambda: False, 1.0)
    assert not diag.named("pass", ERROR) and complete(), (diag.named("pass", ERROR), graph.tail())
    assert not [x for x in diag.items if "silent_s" in x[3]]
