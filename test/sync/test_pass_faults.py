"""faults.py, the PassAssembler's fault detection on its own (no windowing, no rclpy): each check
finds its fault with the counter and the reason the assembler reports, and nothing on a clean stream."""

import dataclasses
import math

from bridge_monitor.sync.faults import (
    DELIVERY_HOLD_NS,
    Channel,
    PassFaults,
    VehicleStats,
    WallClock,
    bad_value,
    refused_text,
)

MS = 1_000_000
S = 1_000_000_000


def _channel(stamps):
    ch = Channel()
    for t in stamps:
        assert ch.order(t, "imu") is None
        ch.gap(t)
        ch.last = t
    return ch


def test_stamp_order_duplicate_late_backwards():
    ch = _channel([0, MS, 2 * MS])
    assert ch.order(3 * MS, "imu") is None
    assert ch.order(2 * MS, "imu").counter == "duplicate"
    assert ch.gap(10 * MS) == (2 * MS, 10 * MS, 7)  # a 8 ms step: 7 samples missing at 1 ms
    ch.lost("imu", 2 * MS, 10 * MS, 7)
    ch.last = 10 * MS
    late = ch.order(5 * MS, "imu")
    assert late.counter == "late" and late.text == "late sample t=0.005 s on imu (newest 0.010 s)"
    back = ch.order(9 * MS, "imu")  # not after the newest and in no gap... 9 ms is in (2, 10): late too
    assert back.counter == "late"
    assert ch.order(MS, "imu").text == "stamp went backwards on imu: t=0.001 s after 0.010 s"
    assert ch.lost("imu", 10 * MS, 2 * S, 1989, S).text == ("fell silent on imu: 1989 imu sample(s) lost between "
                                                          "t=0.010 s and 2.000 s")  # longer than the timeout


def test_the_period_is_learnt_and_jitter_within_half_a_period_is_no_gap():
    ch = _channel([0, MS, 2 * MS])
    assert ch.period == MS
    assert ch.gap(2 * MS + 1_400_000) is None  # 1.4 periods: jitter
    assert ch.gap(2 * MS + 1_600_000) == (2 * MS, 3_600_000, 1)
    assert _channel([0, 10 * MS, 16 * MS]).period == 6 * MS  # a gap first: a shorter step is the period,
    assert _channel([0, 10 * MS, 14 * MS]).period == 10 * MS  # unless under half of it (an odd stamp)


def test_a_stamp_jump_is_held_then_confirmed_or_refused():
    ch = _channel([0, MS])
    far = 5 * S
    take, refused, confirmed = ch.screen(far, (1.0, None), S)
    assert (take, refused, confirmed) == (False, [], [])
    take, refused, confirmed = ch.screen(2 * MS, (1.0, None), S)  # the stream goes on: the jump is refused
    assert take and [x[0] for x in refused] == [far] and confirmed == []
    assert refused_text("imu", far, MS).counter == "future"
    assert refused_text("imu", 0, far).counter == "foreign"
    for k in range(3):
        assert ch.screen(far + k * MS, (1.0, None), S) == (False, [], [])
    take, refused, confirmed = ch.screen(far + 3 * MS, (1.0, None), S)
    assert not take and [x[0] for x in confirmed] == [far + k * MS for k in range(4)]  # a pause: 4 in order


def test_the_rate_bound_counts_per_second_of_stream_time():
    ch = Channel()
    flooded = []
    for k in range(30):
        t = k * 40 * MS  # 25 per second
        flooded.append(ch.flooded(t, S, 20.0))
        ch.last = t
    assert flooded[:20] == [False] * 20 and flooded[20:25] == [True] * 5 and not any(flooded[25:])


def test_a_flood_a_few_seconds_from_another_writers_stamps_is_counted():
    """Two writers on one channel: a stream at 10 per second and a flood at 40 per second whose stamps lie 10 s
    ahead (beyond the stamp jump; about 1.1 s in a CI run). Every switch between them is a new stream time (a
    restart backwards, a pause forwards: the channel forgets its newest stamp); the flood's second is still counted
    apart from the other's and exceeds max_rate 20 (before, each switch began one count anew: never seen)."""
    ch = Channel()
    flooded: dict[bool, list[bool]] = {False: [], True: []}  # per sample, keyed by: is it the flood's
    for k in range(30):
        for flood, t in ((False, k * 100 * MS), *((True, 10 * S + k * 100 * MS + j * 25 * MS) for j in range(4))):
            if ch.last is not None and abs(t - ch.last) > S:
                ch.forget()
            flooded[flood].append(ch.flooded(t, S, 20.0))
            ch.last = t
    assert any(flooded[True])  # the flood is seen
    assert not any(flooded[False])  # the stream at 10 per second is not flooded


def test_values():
    assert bad_value("imu", 0, math.nan, None).text == "NaN specific_force at t=0.000 s"
    assert bad_value("imu", 0, math.inf, None).text == "infinite specific_force at t=0.000 s"
    assert bad_value("laser", 0, math.inf, None) is None  # REP-117: no return
    assert bad_value("odom", 0, 1.0, math.nan).counter == "nan"
    assert bad_value("odom", 0, 1.0, 2.0) is None


class _Clock:
    ns = 0

    def __call__(self):
        return self.ns


def _vehicle(last_stamps, wall=None):
    ch = {k: Channel() for k in ("imu", "laser", "odom")}
    for k, t in last_stamps.items():
        ch[k].last, ch[k].wall = t, wall
    return ch


def test_silence_missing_and_behind():
    pf = PassFaults(timeout_ns=S, jump_ns=S, gap_ns=20 * MS, wall=None)
    quiet = _vehicle({"imu": 2 * S, "laser": 2 * S, "odom": 2 * S})
    assert pf.silence(quiet, 3 * S, 0, 0) is None  # 1 s: not beyond the timeout
    assert pf.silence(quiet, 3 * S + 1, 0, 0) == ""  # every channel: the caller asks unfinished()
    assert pf.unfinished(quiet, 2 * S, 2 * S, 3 * S + 1, 0).startswith("fell silent (no message for 1.000 s")
    laser = _vehicle({"imu": 4 * S, "laser": 2 * S, "odom": 4 * S})
    assert pf.silence(laser, 4 * S, 0, 0).startswith("fell silent on laser (no laser message for 2.000 s")
    none = _vehicle({})
    assert pf.unfinished(none, None, None, 3 * S, S).startswith("missing from the convoy")
    lag = _vehicle({"imu": 3 * S, "laser": 1 * S, "odom": 3 * S})
    assert pf.unfinished(lag, 3 * S, S, 3 * S, 0) == ("behind the convoy: its rows reach t=1.000 s, its newest "
                                                     "message t=3.000 s (its laser topic lags)")


def test_with_a_wall_clock_silence_needs_wall_time_too_and_stalls_do_not_count():
    clock = _Clock()
    wall = WallClock(clock)
    pf = PassFaults(timeout_ns=S, jump_ns=S, gap_ns=20 * MS, wall=wall)
    ch = _vehicle({"imu": 0, "laser": 0, "odom": 0}, wall=0)
    for ms in range(0, 900, 50):  # received 50 ms apart: no stall
        clock.ns = ms * MS
        wall.now()
    assert pf.silence(ch, 5 * S, 0, 0) is None  # 5 s of stream time, 0.85 s of wall time: a lagging topic
    clock.ns += 500 * MS  # the process received nothing for 0.5 s: a stall, not silence
    assert wall.now() == 850 * MS and pf.silence(ch, 5 * S, 0, 0) is None
    for _ in range(4):
        clock.ns += 50 * MS
        wall.now()
    assert pf.silence(ch, 5 * S, 0, 0) is None  # 1.05 s of wall time: within the delivery hold
    for _ in range(80):
        clock.ns += 50 * MS
        wall.now()
    assert wall.now() > DELIVERY_HOLD_NS and pf.silence(ch, 5 * S, 0, 0) == ""


def test_every_counter_says_what_it_counts():
    fields = dataclasses.fields(VehicleStats)
    assert [f.name for f in fields][:2] == ["received", "lost"] and all(f.metadata["doc"] for f in fields)
    st = VehicleStats()
    st.add(Channel().lost("imu", 0, 10 * MS, 9))
    assert st.lost == 9 and st.faulty == 9 and st.as_dict()["lost"] == 9
