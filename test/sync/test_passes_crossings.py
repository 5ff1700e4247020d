"""PassAssembler: a pass holds one crossing of every vehicle, never two crossings mixed, whatever the
delivery order; a crossing a vehicle joined past its window's start (a sync node restarted mid-crossing)
is refused with a reason, never estimated. Pure Python, no rclpy: the DDS tests (test_faults.py,
test_killed_nodes.py) saw these under CPU load."""

import numpy as np
import pytest
from support.faults import FAULTS
from support.synth import synthetic_pass

from bridge_monitor.msgs import sensors as m
from bridge_monitor.sync.passes import PassAssembler, crossing_bounds_ns, shift_stamps

BS, BL = 20.0, 30.0
GAP_NS = 10_000_000_000  # segment k's stamps start k x 10 s in, as test_faults.py publishes them


def _segment(k: int, fault: str | None = None):
    """Crossing k (vehicle 1 at 12 m to vehicle 4 at 57 m), with ``fault`` injected as test_faults.py does."""
    q = shift_stamps(synthetic_pass(seed=k), k * GAP_NS)
    v1, v4 = q.vehicles[0], q.vehicles[-1]
    t0 = m.seconds_to_ns(v1.stamps[np.searchsorted(v1.distance, 12.0)])
    t1 = m.seconds_to_ns(v4.stamps[np.searchsorted(v4.distance, 57.0)])
    s = [x for x in m.sensor_stream(q, clock=False) if t0 <= x[0] <= t1]
    if fault:
        def mid(s, topic, frac=0.5):
            idx = [i for i, x in enumerate(s) if x[1] == topic]
            return idx[int(len(idx) * frac)]
        FAULTS[fault][0](s, mid)
    return s


class _Wall:
    ns = 0

    def __call__(self):
        return self.ns


def _published(segments, lags_s: dict[str, float], speed: float = 3.0):
    """(wall ns, message): the segments published back to back at ``speed`` x their stamps (the 10 s
    between segments takes no wall time), each topic starting with a key of ``lags_s`` delivered that many
    wall seconds late."""
    out, w = [], 0.0
    for s in segments:
        w0, t0 = w, s[0][0]
        for x in s:
            w = max(w, w0 + (x[0] - t0) / speed)
            lag = max((v for k, v in lags_s.items() if x[1].startswith(k)), default=0.0)
            out.append((round(w + lag * 1e9), len(out), x))
    return [(w, x) for w, _, x in sorted(out)]


def _live(arrivals):
    wall = _Wall()
    asm = PassAssembler(4, BS, BL, wall_clock=wall)
    out = []
    for w, x in arrivals:
        wall.ns = w
        out += asm.feed([x])
    return out


def _one_crossing(pd):
    """Every vehicle's window lies in one crossing (segments are 10 s apart, a window lasts ~4 s)."""
    starts = [r.stamps[0] for r in pd.vehicles]
    return max(starts) - min(starts) < 1.0


@pytest.mark.parametrize("lag", [0.0, 0.7, 0.9])
@pytest.mark.slow
def test_a_vehicle_a_crossing_behind_never_mixes_crossings_and_the_silent_one_is_named(lag):
    """Vehicle 2's topics a whole crossing late (1 s of wall time at 3x is 3 s of stamps plus the 10 s
    between segments). Before: the pass dropped for vehicle 1's duplicate stamp was taken up again by
    vehicle 2's late window, which then opened a pass with the others' next crossing: the crossing where
    vehicle 2 falls silent was published as a complete pass (vehicle 2's window from the crossing before),
    and every fault after it was reported one pass late, on the wrong sequence."""
    segments = [_segment(0), _segment(1, "duplicate"), _segment(2, "silent"), _segment(3, "odom_jump"),
                _segment(4)]
    out = _live(_published(segments, {"vehicle_2/": lag}))
    got = [(o.sequence, o.ok, o.vehicle) for o in out]
    assert got == [(1, True, None), (2, False, 1), (3, False, 2), (4, False, 3), (5, True, None)], \
        [(o.sequence, o.reason) for o in out]
    assert "fell silent" in out[2].reason and "odometry jump" in out[3].reason, out[2].reason
    assert all(_one_crossing(o.pass_data) for o in out if o.ok)
    offline = PassAssembler(4, BS, BL).feed([x for s in segments for x in s])
    for a, b in ((out[0], offline[0]), (out[-1], offline[-1])):
        for x, y in zip(a.pass_data.vehicles, b.pass_data.vehicles, strict=True):
            assert np.array_equal(x.stamps, y.stamps) and np.array_equal(x.specific_force, y.specific_force)


def _from_mid_crossing():
    """Two runs; the stream begins when vehicle 1 is 1.5 m into its window (vehicles 1 and 2 inside it,
    3 and 4 before it), as a sync node restarted mid-crossing sees it."""
    p1 = synthetic_pass(seed=1)
    p2 = shift_stamps(synthetic_pass(seed=2), crossing_bounds_ns(p1)[1] + 1_000_000, sequence=2)
    v1 = p1.vehicles[0]
    t_join = m.seconds_to_ns(v1.stamps[np.searchsorted(v1.distance, BS - 1.0 + 1.5)])
    stream = list(m.sensor_stream(p1, clock=False)) + list(m.sensor_stream(p2, clock=False))
    return [x for x in stream if x[0] >= t_join], p2


@pytest.mark.parametrize("live", [False, True])
def test_a_crossing_joined_mid_window_is_refused_and_the_next_one_assembled(live):
    """Before: vehicles 3 and 4 opened pass 1 with their windows of the first crossing, and it waited for
    vehicles 1 and 2 (inside theirs when the stream began) to take their windows of the second crossing
    into it; here it was then dropped for a misleading "vehicle_3: odometry jump -63.500 m" (vehicle 3's
    exit extension met its route's restart)."""
    stream, p2 = _from_mid_crossing()
    if live:
        out = _live([(x[0] // 8, x) for x in stream])
    else:
        out = PassAssembler(4, BS, BL).feed(stream)
    assert [(o.sequence, o.ok, o.vehicle) for o in out] == [(1, False, 1), (2, True, None)], \
        [o.reason for o in out]
    assert out[0].reason.startswith("vehicle_1: joined the crossing at 20.5"), out[0].reason
    assert "inside the window" in out[0].reason
    want = PassAssembler(4, BS, BL).feed(m.sensor_stream(p2, clock=False))[0].pass_data
    for x, y in zip(out[1].pass_data.vehicles, want.vehicles, strict=True):
        assert np.array_equal(x.stamps, y.stamps) and np.array_equal(x.distance, y.distance)


@pytest.mark.parametrize("lag", [{"vehicle_3/laser": 0.9}, {"vehicle_1/odom": 0.9}, {"vehicle_4/": 0.6}])
@pytest.mark.slow
def test_a_faulty_sample_is_judged_on_its_own_crossing_when_a_topic_lags(lag):
    """A faulty sample is judged when its vehicle's rows reach its stamp (as stamp gaps are). Before, it was
    judged on arrival: with vehicle 3's laser a crossing late, its rows were still in the crossing before
    when its backwards IMU stamp came, so the crossing it belongs to was published as complete; with
    vehicle 1's odometry late, so was the crossing of its duplicate laser stamp, and its frame_id fault
    was reported as the IMU sample it left missing. (All of vehicle 4 late: the control.)"""
    names = ["nan", "backwards", "duplicate", "frame"]
    segments = [_segment(0)] + [_segment(k, n) for k, n in enumerate(names, start=1)] + [_segment(len(names) + 1)]
    out = _live(_published(segments, lag))
    want = [(1, True, None)] + [(k, False, FAULTS[n][1]) for k, n in enumerate(names, start=2)]
    assert [(o.sequence, o.ok, o.vehicle) for o in out] == want + [(len(names) + 2, True, None)], \
        [(o.sequence, o.reason) for o in out]
    for o, n in zip(out[1:-1], names, strict=True):
        assert FAULTS[n][2] in o.reason, (n, o.reason)


@pytest.mark.slow
def test_a_stamp_restart_reaching_a_lagging_vehicle_last_keeps_its_crossing():
    """A new run from stamp 0 (test_sync_real_vans.py's streams) with vehicle 2's topics 0.3 s late: vehicle 1
    opens a pass in the new run, and vehicle 2's restart joins that run instead of dropping it (before, it did,
    and the live test lost that pass under load). All three passes of the new runs are complete and equal to
    the offline ones."""
    from support.streams import EPOCH_NS, trimmed_stream

    p, q = synthetic_pass(seed=31), synthetic_pass(seed=32)
    cut = trimmed_stream(p, 20 * 10**9)
    streams = [cut[: len(cut) // 2], trimmed_stream(p, 0), trimmed_stream(q, 10 * 10**9), trimmed_stream(p, EPOCH_NS)]
    offline = PassAssembler(4, BS, BL, frames={"imu": "imu_link"}).feed([x for s in streams for x in s])
    wall = _Wall()
    asm = PassAssembler(4, BS, BL, frames={"imu": "imu_link"}, wall_clock=wall)
    out = []
    for w, x in _published(streams, {"vehicle_2/": 0.3}):
        wall.ns = w
        out += asm.feed([x])
    assert [(o.ok, o.vehicle) for o in out] == [(False, 1), (True, None), (True, None), (True, None)], \
        [o.reason for o in out]
    assert "stamps restarted" in out[0].reason and [o.ok for o in offline] == [False, True, True, True]
    for a, b in zip(out[1:], offline[1:], strict=True):
        assert a.pass_data.stamp_origin_ns == b.pass_data.stamp_origin_ns
        for x, y in zip(a.pass_data.vehicles, b.pass_data.vehicles, strict=True):
            assert np.array_equal(x.stamps, y.stamps) and np.array_equal(x.specific_force, y.specific_force)
