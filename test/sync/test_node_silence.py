"""A vehicle's silence judged on the sync node's clock (``PassAssembler.tick``), with a fake clock: reported
within ``timeout`` + one tick without waiting for its next sample or for ``timeout`` of the others' stamps
(they need only lead it by timeout / 2), its pass dropped on the clock after the delivery hold, and kept when
its samples come late but whole; a stopped stream,
a paused replay (the sim clock standing still), a clock going back and a stall of the node blame no vehicle."""

import numpy as np
import pytest
from support.synth import synthetic_pass

from bridge_monitor.msgs import sensors as m
from bridge_monitor.sync.faults import DELIVERY_HOLD_NS, NodeSilence
from bridge_monitor.sync.passes import PassAssembler

NS = 1_000_000_000
TICK = NS // 10  # the sync node's watchdog period
SILENT_AT = 3 * NS  # vehicle 2 sends nothing from here on (it is on the bridge: 20..50 m at 10 m/s)


def _run(slow: float = 1.0, silent: int | None = 2, stop_all_at: int | None = None, timeout: float = 1.0,
         silent_at: int = SILENT_AT):
    """Feed the synthetic pass one message at a time, the node clock at ``slow`` x its stamps (slow > 1: the
    others' stamps advance slower than the clock, as from a publisher that lags), ticking every 0.1 s of
    node clock. Returns (outcomes with the node clock when each came, silences seen at each tick)."""
    stream = list(m.sensor_stream(synthetic_pass(seed=1), clock=False))
    asm = PassAssembler(4, 20.0, 30.0, timeout=timeout)  # no wall clock: only stream time and the ticks
    out, seen, next_tick = [], [], 0
    for t, topic, typ, data in stream:
        clock = int(t * slow)
        if stop_all_at is not None and t >= stop_all_at:
            break
        while next_tick <= clock:
            seen.append((next_tick, asm.tick(next_tick)))
            out += [(next_tick, o) for o in asm.pop_outcomes()]
            next_tick += TICK
        if silent is not None and t >= silent_at and topic.startswith(f"vehicle_{silent}/"):
            continue
        out += [(clock, o) for o in asm.feed([(t, topic, typ, data)])]
    if stop_all_at is not None:  # nothing more arrives; the node's clock goes on for 10 s
        for _ in range(100):
            seen.append((next_tick, asm.tick(next_tick)))
            out += [(next_tick, o) for o in asm.pop_outcomes()]
            next_tick += TICK
    return out, seen


@pytest.mark.parametrize("slow", [6.0, 8.0])
def test_a_silent_vehicle_is_reported_within_timeout_plus_a_tick_and_dropped_after_the_delivery_hold(slow):
    """Reported on the clock at ``timeout``; the pass dropped on the clock at the delivery hold (its samples could
    still be on their way). The others' stamps at 1/6 and 1/8 of the clock: the stamp rule would take 6-8 s."""
    out, seen = _run(slow=slow)
    dropped = [(c, o) for c, o in out if not o.ok]
    assert dropped, out
    clock, o = dropped[0]
    assert o.vehicle == 2 and "no message for" in o.reason and "of the sync node's clock" in o.reason, o.reason
    # silent since its last message, just before SILENT_AT in stamps, SILENT_AT * slow on the clock
    assert SILENT_AT * slow + DELIVERY_HOLD_NS - TICK < clock <= SILENT_AT * slow + DELIVERY_HOLD_NS + 2 * TICK, (
        clock, o.reason)
    # the diagnostics' list names it before, from timeout on once the others lead it by timeout / 2 (half a second
    # of stamps: slow / 2 s of clock), and names no other vehicle
    first = next(c for c, silent in seen if silent)
    reported = SILENT_AT * slow + max(NS, slow * NS / 2)
    assert reported - TICK < first <= reported + 2 * TICK and first < clock, first
    assert all({i for i, _ in silent} <= {2} for _, silent in seen)


def test_a_vehicle_whose_samples_come_late_but_whole_completes_its_pass():
    """Vehicle 2's samples held up for 3 s of the node's clock mid-pass (a reliable link repairing a lost sample
    at the writer's next heartbeat, 3 s in Fast DDS), then delivered at once: reported silent meanwhile, but the
    pass completes, exactly as with no delay."""
    stream = list(m.sensor_stream(synthetic_pass(seed=1), clock=False))
    clock = [0]
    asm = PassAssembler(4, 20.0, 30.0, timeout=1.0, wall_clock=lambda: clock[0])
    held, out, seen, next_tick = [], [], [], 0
    release = SILENT_AT + 3 * NS  # on the clock, which runs with the stamps
    for x in stream:
        while next_tick <= x[0]:
            clock[0] = next_tick
            if next_tick >= release and held:
                out += asm.feed(held)
                held = []
            seen.append(asm.tick(next_tick))
            out += asm.pop_outcomes()
            next_tick += TICK
        clock[0] = x[0]
        if SILENT_AT <= x[0] and x[1].startswith("vehicle_2/") and next_tick <= release:
            held.append(x)
            continue
        out += asm.feed([x])
    out += asm.feed(held)
    whole = PassAssembler(4, 20.0, 30.0, timeout=1.0).feed(stream)
    assert any(2 in {i for i, _ in silent} for silent in seen)  # reported while its samples were held
    assert [o.ok for o in out] == [True] == [o.ok for o in whole], [o.reason for o in out]
    for a, b in zip(out[0].pass_data.vehicles, whole[0].pass_data.vehicles, strict=True):
        assert np.array_equal(a.stamps, b.stamps) and np.array_equal(a.specific_force, b.specific_force)


def test_a_vehicle_that_sends_nothing_of_the_pass_is_missing_from_the_convoy():
    """Silent from the start (no message of this pass): the node's clock names it missing, not silent (the
    others' stamps at 1/4 of the clock, so that the clock's hold ends before the stamp rule)."""
    out, _ = _run(slow=4.0, silent_at=0)
    dropped = [o for _, o in out if not o.ok]
    assert dropped and dropped[0].vehicle == 2, out
    assert dropped[0].reason.startswith("vehicle_2: missing from the convoy (no message since the pass began"), out
    assert "of the sync node's clock" in dropped[0].reason


def test_slow_stamps_alone_do_not_report_in_time():
    """Why the tick is needed: with the others' stamps at 1/4 of the clock, stream time reaches timeout 4 s
    of clock time after the silence (the tick reports it as soon as the others lead by timeout / 2: 2.1 s at
    this speed, 1.1 s at half speed)."""
    asm = PassAssembler(4, 20.0, 30.0, timeout=1.0)
    stream = [x for x in m.sensor_stream(synthetic_pass(seed=1), clock=False)
              if not (x[0] >= SILENT_AT and x[1].startswith("vehicle_2/"))]
    stamp_rule = [(t, o) for t, *rest in stream for o in asm.feed([(t, *rest)]) if not o.ok]
    assert stamp_rule and 4 * (stamp_rule[0][0] - SILENT_AT) >= 4 * NS  # 4 s of clock, not 1.1 s
    assert "no message for" in stamp_rule[0][1].reason


def test_a_stopped_stream_blames_no_vehicle():
    """Every vehicle silent at once (a paused replay without use_sim_time, a publisher gone, a parked convoy):
    no vehicle is named and no pass is dropped by the ticks (the node's stream rule says the stream stopped)."""
    out, seen = _run(silent=None, stop_all_at=SILENT_AT)
    assert not out and len(seen) > 100 and not any(silent for _, silent in seen)


def test_a_clock_standing_still_times_nothing_out():
    """With use_sim_time a paused replay stops /clock: however often the node looks, no silence grows."""
    ns = NodeSilence(2)
    ns.tick(5 * NS, [10, 10])
    assert all(ns.tick(5 * NS, [10, 10]) == [0, 0] for _ in range(1000))
    assert ns.tick(5 * NS + TICK, [11, 10]) == [0, TICK]


def test_a_clock_going_back_or_a_stall_restarts_every_silence():
    ns = NodeSilence(2)
    ns.tick(10 * NS, [1, 1])
    assert ns.tick(12 * NS, [2, 1]) == [0, 2 * NS]
    assert ns.tick(3 * NS, [2, 1]) == [0, 0]  # a replayed bag looped: its /clock went back
    assert ns.tick(3 * NS + TICK, [2, 1]) == [TICK, TICK]
    ns.restart()  # the node stalled
    assert ns.tick(9 * NS, [2, 1]) == [0, 0]
    assert ns.stream_alive(NS) and not NodeSilence(1).stream_alive(NS)


def test_a_runtime_timeout_change_reaches_the_ticks():
    asm = PassAssembler(4, 20.0, 30.0, timeout=1.0)
    asm.tick(0)
    asm.add_imu(1, 0, "vehicle_1/imu_link", 9.8)  # vehicle 1 heard, the others not
    assert [i for i, _ in asm.tick(NS // 2)] == []
    assert [i for i, _ in asm.tick(2 * NS)] == []  # nobody heard within timeout: the stream stopped
    asm.add_imu(1, 1000, "vehicle_1/imu_link", 9.8)
    assert [i for i, _ in asm.tick(2 * NS + TICK)] == [2, 3, 4]
    asm.reconfigure(timeout=5.0)
    assert asm.tick(2 * NS + 2 * TICK) == []


def test_a_vehicle_whose_stream_ended_is_not_named_while_the_others_backlog_is_worked_through():
    """Vehicle 1's last messages arrive 3 s of clock before the others' (a loaded node at the end of a bag
    works through their backlog): their stamps never pass vehicle 1's newest, so vehicle 1 is not named on the
    clock (a live bag regression run at load average 31 had it so before this rule) and the pass completes."""
    stream = list(m.sensor_stream(synthetic_pass(seed=1), clock=False))
    clock = [0]
    asm = PassAssembler(4, 20.0, 30.0, timeout=1.0, wall_clock=lambda: clock[0])  # the node's wall clock too
    early = [x for x in stream if x[0] < SILENT_AT]
    v1 = [x for x in stream if x[0] >= SILENT_AT and x[1].startswith("vehicle_1/")]
    rest = [x for x in stream if x[0] >= SILENT_AT and not x[1].startswith("vehicle_1/")]
    out = []
    for x in early + v1:
        clock[0] = x[0] if x[0] < SILENT_AT else SILENT_AT
        out += asm.feed([x])
    asm.tick(clock[0])
    for k, x in enumerate(rest):
        if k % 100 == 0:  # 3 s of clock for the backlog
            clock[0] += 3 * NS * 100 // len(rest)
            assert asm.tick(clock[0]) == []
            out += asm.pop_outcomes()
        out += asm.feed([x])
    assert clock[0] > SILENT_AT + 2 * NS and [o.ok for o in out] == [True], [o.reason for o in out]


def test_after_a_stall_a_vehicle_not_heard_since_has_the_stall_s_length_more():
    """After the node stalled for 12 s its queued samples come in topic by topic: vehicle 2's last. It is not
    named at timeout (1 s) while the others' backlog is worked through, only at timeout + 12 s; once heard, its
    grace ends and silence counts as before."""
    asm = PassAssembler(2, 20.0, 30.0, timeout=1.0)
    for i in (1, 2):
        asm.add_imu(i, 0, f"vehicle_{i}/imu_link", 9.8)
    asm.tick(0)
    asm.restart_silence(12 * NS)  # the node's watchdog saw its own 12 s stall
    asm.tick(12 * NS)
    for k in range(1, 30):  # vehicle 1's backlog: 3 s of clock, its stamps 10 s ahead of vehicle 2's newest
        asm.add_imu(1, k * NS // 3, "vehicle_1/imu_link", 9.8)
        assert asm.tick(12 * NS + k * TICK) == []
    assert asm.tick(24 * NS + TICK) == []  # timeout + 12 s from the restart not yet passed
    asm.add_imu(1, 11 * NS, "vehicle_1/imu_link", 9.8)
    assert [i for i, _ in asm.tick(25 * NS + 2 * TICK)] == [2]  # past it: vehicle 2 was silent after all

    asm.restart_silence(12 * NS)
    asm.tick(30 * NS)
    asm.add_imu(1, 12 * NS, "vehicle_1/imu_link", 9.8)
    asm.add_imu(2, NS, "vehicle_2/imu_link", 9.8)
    asm.tick(30 * NS + TICK)  # vehicle 2 heard since the stall: no grace left
    asm.add_imu(1, 13 * NS, "vehicle_1/imu_link", 9.8)
    assert [i for i, _ in asm.tick(31 * NS + 2 * TICK)] == [2]


def test_a_stall_s_grace_needs_the_vehicle_heard_after_the_restart_tick():
    ns = NodeSilence(2)
    ns.tick(0, [1, 1])
    ns.restart(5 * NS)
    ns.tick(5 * NS, [2, 2])  # counted before the restart tick: possibly the stall's own backlog
    assert [ns.grace(0), ns.grace(1)] == [5 * NS, 5 * NS]
    ns.tick(5 * NS + TICK, [3, 2])
    assert [ns.grace(0), ns.grace(1)] == [0, 5 * NS]
    ns.restart()  # a clock going back: no stall to wait for
    assert [ns.grace(0), ns.grace(1)] == [0, 0]
