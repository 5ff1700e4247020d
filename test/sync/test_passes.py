"""PassAssembler (the sync node's core), without ROS: windows, joins and every fault."""

import math

import numpy as np
import pytest
from support.faults import FAULTS, replace_data
from support.synth import synthetic_pass

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import estimate
from bridge_monitor.estimation.synchronisation import FIT_EXTENSION_S, fit_slice
from bridge_monitor.msgs import sensors as m
from bridge_monitor.sync.faults import DELIVERY_HOLD_NS
from bridge_monitor.sync.passes import PassAssembler, crossing_bounds_ns, shift_stamps

BS, BL, MARGIN = 20.0, 30.0, 1.1


def _two_passes():
    p1 = synthetic_pass(seed=1)
    _, last = crossing_bounds_ns(p1)
    p2 = shift_stamps(synthetic_pass(seed=2), last + 1_000_000, sequence=2)
    return p1, p2, list(m.sensor_stream(p1)) + list(m.sensor_stream(p2))


def _window(rec, margin=MARGIN, after=0.0):
    """The estimator's crop_slice + fit_slice of the full record, with the sync margin: FIT_EXTENSION_S
    before, ``after`` s after (0 for a constant speed: least squares, which needs nothing beyond the crop)."""
    i0 = int(np.argmax(rec.distance >= BS - margin)) - 1  # one sample before
    i1 = int(np.argmax(rec.distance > BS + BL + margin))  # one sample after
    return rec.slice(fit_slice(rec.stamps, slice(i0, i1 + 1), FIT_EXTENSION_S, after))


def _assert_same(a, b):
    for name in ("stamps", "specific_force", "laser_range", "distance", "speed"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_clean_passes_are_exact_windows():
    p1, p2, stream = _two_passes()
    asm = PassAssembler(4, BS, BL, margin=MARGIN)
    out = asm.feed(stream)
    assert [o.sequence for o in out] == [1, 2] and all(o.ok for o in out)
    for o, p in zip(out, (p1, p2), strict=True):
        assert o.pass_data.bridge_start == BS and o.pass_data.bridge_length == BL
        assert o.pass_data.sequence == o.sequence
        for got, rec in zip(o.pass_data.vehicles, p.vehicles, strict=True):
            _assert_same(got, _window(rec))
            assert got.distance[-2] <= BS + BL + MARGIN < got.distance[-1]  # closed at the crop end
    st = asm.stats()
    assert all(s.lost == s.late == s.duplicate == s.backwards == s.nan == s.odom_jumps == 0 for s in st)
    assert st[0].received == 3 * (len(p1.vehicles[0]) + len(p2.vehicles[0]))


@pytest.mark.parametrize("variation", [0.0, 0.02])
def test_windows_give_the_estimator_what_the_full_record_gives(variation):
    """The default margin (the estimator's 1 m crop) and the exit extension only where the estimator fits
    over it: a varying speed (set-membership positions). The MAC then equals the full record's, bit for bit."""
    p = synthetic_pass(seed=5, speed_variation=variation)
    out = PassAssembler(4, BS, BL).feed(m.sensor_stream(p))
    assert len(out) == 1 and out[0].ok
    live, offline = estimate(out[0].pass_data), estimate(p)
    assert live.valid and live.mac_mean == offline.mac_mean and live.mode_shapes == offline.mode_shapes
    fits = offline.window["position_fit"]
    assert fits == (["feasible"] * 4 if variation else ["lsq"] * 4)
    for got, rec in zip(out[0].pass_data.vehicles, p.vehicles, strict=True):
        _assert_same(got, _window(rec, 1.0, FIT_EXTENSION_S if variation else 0.0))


def test_channels_out_of_order_are_joined_by_stamp():
    """DDS keeps order per topic only: feed all imu, then all laser, then all odom of a vehicle."""
    p1 = synthetic_pass(vehicles=2, seed=3)
    stream = list(m.sensor_stream(p1, clock=False))
    key = {"imu": 0, "laser": 1, "odom": 2}
    stream.sort(key=lambda x: (x[1].split("/")[0], key[x[1].split("/")[1]], x[0]))
    out = PassAssembler(2, BS, BL, margin=MARGIN).feed(stream)
    assert len(out) == 1 and out[0].ok
    for got, rec in zip(out[0].pass_data.vehicles, p1.vehicles, strict=True):
        _assert_same(got, _window(rec))


def _in_window_index(stream, topic, which=0.5):
    """Index in ``stream`` of a message on ``topic`` about mid-bridge (fraction ``which`` of it)."""
    idx = [k for k, x in enumerate(stream) if x[1] == topic and x[0] < 6_000_000_000]
    return idx[int(len(idx) * which)]


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_fault_drops_pass_and_next_pass_is_clean(fault):
    inject, vehicle, text, counter = FAULTS[fault]
    _, p2, stream = _two_passes()
    inject(stream, _in_window_index, until=6_500_000_000)  # pass 2 starts at 6.7 s
    asm = PassAssembler(4, BS, BL, margin=MARGIN)
    out = asm.feed(stream)
    assert [o.sequence for o in out] == [1, 2]
    bad, good = out
    assert not bad.ok and bad.vehicle == vehicle
    assert bad.reason.startswith(f"vehicle_{vehicle}: ") and text in bad.reason, bad.reason
    assert good.ok, good.reason
    for got, rec in zip(good.pass_data.vehicles, p2.vehicles, strict=True):
        _assert_same(got, _window(rec))
    if counter:
        assert getattr(asm.stats()[vehicle - 1], counter) >= 1
    assert asm.passes_ok == 1 and asm.passes_dropped == 1


def test_late_sample_is_counted():
    _, _, stream = _two_passes()
    k = _in_window_index(stream, "vehicle_1/imu")
    late = stream.pop(k)
    stream.insert(k + 40, late)
    asm = PassAssembler(4, BS, BL, margin=MARGIN)
    out = asm.feed(stream)
    assert not out[0].ok and "lost" in out[0].reason and out[1].ok
    assert asm.stats()[0].late == 1 and asm.stats()[0].lost == 1


def test_faults_outside_a_crossing_do_not_drop_it():
    _, _, stream = _two_passes()
    k = next(k for k, x in enumerate(stream) if x[1] == "vehicle_1/imu" and x[0] == 100_000_000)  # x = 4 m
    replace_data(stream, k, m.encode_imu(stream[k][0], 1, math.nan))
    asm = PassAssembler(4, BS, BL, margin=MARGIN)
    out = asm.feed(stream)
    assert [o.ok for o in out] == [True, True] and asm.stats()[0].nan == 1


def test_expire_drops_an_open_pass():
    p1 = synthetic_pass()
    stream = [x for x in m.sensor_stream(p1) if x[0] < 3_000_000_000]
    asm = PassAssembler(4, BS, BL, margin=MARGIN)
    assert asm.feed(stream) == [] and asm.pass_open
    asm.expire()
    out = asm.pop_outcomes()
    assert len(out) == 1 and not out[0].ok and "fell silent" in out[0].reason and not asm.pass_open


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"vehicle_count": 0}, "vehicle_count"),
        ({"bridge_length": 0.0}, "bridge_length"),
        ({"margin": 0.9}, "margin"),
        ({"timeout": 0.0}, "timeout"),
        ({"max_odom_step": -1.0}, "max_odom_step"),
    ],
)
def test_bad_configuration(kwargs, text):
    args = {"vehicle_count": 4, "bridge_start": BS, "bridge_length": BL} | kwargs
    with pytest.raises(InputError, match=text):
        PassAssembler(**args)


def test_shift_stamps_is_exact():
    p = synthetic_pass(vehicles=2)
    q = shift_stamps(p, 123_456_789_000, sequence=5)
    assert q.sequence == 5
    assert np.array_equal(
        m.seconds_to_ns(q.vehicles[1].stamps), m.seconds_to_ns(p.vehicles[1].stamps) + 123_456_789_000
    )


def test_new_crossing_before_the_last_ended_drops_it():
    """Vehicle 2 falls silent and the next crossing begins within the timeout."""
    _, p2, stream = _two_passes()
    k = _in_window_index(stream, "vehicle_2/odom", 0.5)
    t = stream[k][0]
    t2 = p2.vehicles[0].stamps[0] * 1e9
    stream[:] = [x for x in stream if not (x[1].startswith("vehicle_2/") and t < x[0] < t2)]
    out = PassAssembler(4, BS, BL, margin=MARGIN, timeout=5.0).feed(stream)
    assert [o.ok for o in out] == [False, True]
    assert out[0].reason.startswith("vehicle_2: fell silent")


class _FakeWall:
    """A wall clock [ns] advanced by hand, for PassAssembler(wall_clock=...)."""

    def __init__(self):
        self.ns = 0

    def __call__(self):
        return self.ns


def _lagging(stream, topic_prefix, lag_ns):
    """The stream with every message on ``topic_prefix`` delivered ``lag_ns`` of stream time late,
    as one topic of a fast replay can be."""
    return sorted(stream, key=lambda x: x[0] + (lag_ns if x[1].startswith(topic_prefix) else 0))


def test_lagging_topic_in_a_fast_replay_is_not_silence():
    """Vehicle 3's messages arrive 1.5 s of stream time behind the others' (> timeout), but only 0.19 s of
    wall time (an 8x replay): with a wall clock it is not silent and the pass is complete; without one
    the stream-time rule (offline bags, where topics are merged by stamp) takes it for missing."""
    p1 = synthetic_pass(seed=7)
    stream = _lagging(list(m.sensor_stream(p1)), "vehicle_3/", 1_500_000_000)
    wall = _FakeWall()
    asm = PassAssembler(4, BS, BL, timeout=1.0, wall_clock=wall)
    out = []
    for item in stream:
        wall.ns = item[0] // 8  # 8x replay: wall time follows the stream at 1/8
        out += asm.feed([item])
    assert [o.ok for o in out] == [True]
    out = PassAssembler(4, BS, BL, timeout=1.0).feed(stream)
    assert not out[0].ok and out[0].reason.startswith("vehicle_3: missing from the convoy")


def test_silent_vehicle_is_found_in_wall_time_too():
    """Vehicle 2 stops mid-pass while the others go on at a third of real time: dropped once it has been silent
    for ``timeout`` of stream time and for the delivery hold (5 s) of wall time, naming it: not at 1 s of stream
    time (3 s of wall time), when its samples could still be on their way."""
    p1 = synthetic_pass(seed=8)
    stream = list(m.sensor_stream(p1))
    t_stop = stream[_in_window_index(stream, "vehicle_2/odom", 0.4)][0]
    stream = [x for x in stream if not (x[1].startswith("vehicle_2/") and x[0] > t_stop)]
    wall = _FakeWall()
    asm = PassAssembler(4, BS, BL, timeout=1.0, wall_clock=wall)
    out, dropped_at = [], None
    for item in stream:
        wall.ns = 3 * item[0]  # the stamps at a third of real time
        new = asm.feed([item])
        if new and dropped_at is None:
            dropped_at = item[0]
        out += new
    assert len(out) == 1 and out[0].reason.startswith("vehicle_2: fell silent"), out
    hold = DELIVERY_HOLD_NS / 3  # in stamps
    assert hold < dropped_at - t_stop < hold + 0.05e9, (dropped_at, t_stop)


def test_live_a_vehicle_back_only_in_the_next_crossing_ends_the_pass_naming_it():
    """Live (a wall clock, at real time), vehicle 4 sends nothing of the first crossing and comes back in the
    second: at its first sample the first pass is dropped naming it (its stamps begin over ``timeout`` after the
    pass did, and its topics are each in order, so nothing older can still come from it), without waiting for the
    delivery hold and without its rows of the second crossing joining the first; the second pass completes, as
    offline."""
    p1, p2, stream = _two_passes()
    _, end1 = crossing_bounds_ns(p1)
    stream = [x for x in stream if not (x[1].startswith("vehicle_4/") and x[0] <= end1)]
    wall = _FakeWall()
    asm = PassAssembler(4, BS, BL, margin=MARGIN, wall_clock=wall)
    out = []
    for item in stream:
        wall.ns = item[0]
        out += [(item[0], o) for o in asm.feed([item])]
    assert [o.ok for _, o in out] == [False, True], [o.reason for _, o in out]
    at, o = out[0]
    assert o.vehicle == 4 and o.reason.startswith("vehicle_4: missing from the convoy") and "its first at" in o.reason
    assert at == m.seconds_to_ns(p2.vehicles[3].stamps[0]), at  # at its first sample
    alone = PassAssembler(4, BS, BL, margin=MARGIN).feed(list(m.sensor_stream(p2)))[0].pass_data
    for got, want in zip(out[1][1].pass_data.vehicles, alone.vehicles, strict=True):
        _assert_same(got, want)


def test_timeout_changed_at_run_time_reaches_the_silence_rule():
    """The sync node changes ``timeout`` at run time by setting ``asm.timeout_ns``: the silence rule must use
    the new value, as an assembler built with it does (vehicle 2 silent 2 s mid-pass while the others go on:
    silent under a 1 s timeout, a gap under 5 s)."""
    _, _, stream = _two_passes()
    k = _in_window_index(stream, "vehicle_2/odom", 0.5)
    t = stream[k][0]
    stream[:] = [x for x in stream if not (x[1].startswith("vehicle_2/") and t < x[0] < t + 2e9)]
    short = PassAssembler(4, BS, BL, margin=MARGIN, timeout=1.0).feed(list(stream))
    changed = PassAssembler(4, BS, BL, margin=MARGIN, timeout=1.0)
    changed.timeout_ns = 5_000_000_000
    long_ = PassAssembler(4, BS, BL, margin=MARGIN, timeout=5.0).feed(list(stream))
    assert "fell silent" in short[0].reason and "fell silent" not in long_[0].reason, (short, long_)
    assert [(o.ok, o.reason) for o in changed.feed(list(stream))] == [(o.ok, o.reason) for o in long_]
