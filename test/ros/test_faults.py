"""Bad input through a real publisher: each fault drops its pass with an ERROR diagnostic naming the
vehicle and the reason; the nodes keep running and the next good pass is estimated normally."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Float64
from support.faults import FAULTS, ISSUE_FAULTS
from support.rosutil import publish_paced, sync_follower

from bridge_monitor.estimation import estimate
from bridge_monitor.msgs import sensors as m
from bridge_monitor.ros.diagnostics import ERROR, level_of, values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos, sensor_qos
from bridge_monitor.sync.passes import PassAssembler, shift_stamps

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("live")]  # load-sensitive: docs/setup.md
_TYPES = {m.IMU_TYPE: Imu, m.RANGE_TYPE: Range, m.ODOM_TYPE: Odometry}
PASS_GAP_NS = 10_000_000_000


def trimmed_stream(pd, k):
    """Pass k (stamps shifted by k x 10 s), only the part around the bridge: vehicle 1 at 12 m to
    vehicle 4 at 57 m (windows 18.9 .. 51.1 m plus 0.5 s on each side)."""
    q = shift_stamps(pd, k * PASS_GAP_NS)
    v1, v4 = q.vehicles[0], q.vehicles[-1]
    t0 = m.seconds_to_ns(v1.stamps[np.searchsorted(v1.distance, 12.0)])
    t1 = m.seconds_to_ns(v4.stamps[np.searchsorted(v4.distance, 57.0)])
    return [x for x in m.sensor_stream(q, clock=False) if t0 <= x[0] <= t1]


def _mid(s, topic, frac=0.5):
    idx = [k for k, x in enumerate(s) if x[1] == topic]
    return idx[int(len(idx) * frac)]


def test_each_fault_drops_its_pass_and_the_next_is_estimated(probe, graph, offline):
    pd, _ = offline("intact")
    passes = [trimmed_stream(pd, 0)]
    for k, name in enumerate(ISSUE_FAULTS, start=1):
        s = trimmed_stream(pd, k)
        FAULTS[name][0](s, _mid)
        passes.append(s)
    passes.append(trimmed_stream(pd, len(ISSUE_FAULTS) + 1))
    # the offline core on exactly these messages: the good passes' MACs
    asm = PassAssembler(4, pd.bridge_start, pd.bridge_length)
    expected = [estimate(o.pass_data).mac_mean for s in passes for o in asm.feed(s) if o.ok]
    assert len(expected) == 2

    macs, errors = [], {}

    def on_diag(msg):
        for st in msg.status:
            if st.name == "sync: pass" and level_of(st) == ERROR[0]:
                v = values_of(st)
                errors[int(v["sequence"])] = v

    subs = [
        probe.create_subscription(Float64, "/bridge_monitor/mac", lambda x: macs.append(x.data),
                                  result_qos(reader=True)),
        probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos()),
    ]
    qos = sensor_qos("reliable")
    pubs = {}
    for i in range(1, 5):
        for kind, topic in m.vehicle_topics(i).items():
            pubs[topic] = probe.create_publisher(_TYPES[m.MSG_TYPES[kind]], "/" + topic, qos)
    follower = sync_follower(probe, pubs)
    try:
        procs = [graph.start("sync"), graph.start("estimator")]
        assert probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 30, procs)
        probe.spin_until(lambda: False, 1.0)  # let the estimator connect too
        for s in passes:  # up to 3 x real time, as fast as a loaded sync node takes them
            publish_paced(probe, pubs, s, 3.0, follower=follower)

        def report():  # one string, so pytest shows all of it (a tuple's repr is cut to a line)
            return "\n".join([
                f"MACs {macs}",
                *(f"pass {k}: {v['vehicle']}: {v['reason']}" for k, v in sorted(errors.items())),
                f"sync backlog: most {follower.backlog.most} messages of a topic, "
                f"waited {follower.backlog.waited_s:.1f} s",
                graph.tail(),
            ])

        assert probe.spin_until(lambda: len(macs) >= 2 and len(errors) >= len(ISSUE_FAULTS), 30, procs), report()
        probe.spin_until(lambda: False, 1.0)
        assert len(macs) == 2 and macs == pytest.approx(expected, abs=1e-12)
        for seq, name in enumerate(ISSUE_FAULTS, start=2):
            _, vehicle, text, _ = FAULTS[name]
            v = errors[seq]
            assert v["vehicle"] == f"vehicle_{vehicle}" and text in v["reason"], f"pass {seq} ({name}):\n{report()}"
        assert sorted(errors) == list(range(2, 2 + len(ISSUE_FAULTS)))
        assert all(p.poll() is None for p in procs)  # no crash
    finally:
        for x in subs:
            probe.destroy_subscription(x)
        for p in pubs.values():
            probe.destroy_publisher(p)
        follower.close()
