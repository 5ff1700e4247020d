"""bridge_monitor.ros.pacing: wall-clock deadlines of a stamped stream, on a hand-driven clock (no rclpy)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bridge_monitor.ros.pacing import TOLERANCE_S, Backlog, Pacer

S = 1_000_000_000  # ns per s


class FakeClock:
    def __init__(self, now: float = 100.0):
        self.now = now

    def __call__(self) -> float:
        return self.now

    def wait(self, seconds: float) -> None:
        self.now += seconds


def test_first_stamp_is_due_at_once_and_later_ones_at_their_stamp_difference_over_the_rate():
    clock = FakeClock()
    p = Pacer(2.0, clock)
    assert p.delay(5 * S) == 0.0  # anchors (wall 100 s, stamp 5 s)
    assert p.delay(6 * S) == pytest.approx(0.5)  # 1 s of stamps at 2x real time
    clock.now += 0.2
    assert p.delay(6 * S) == pytest.approx(0.3)
    clock.now += 0.3
    assert p.delay(6 * S) == 0.0


def test_a_rate_change_and_a_rebase_re_anchor_at_the_next_stamp():
    clock = FakeClock()
    p = Pacer(1.0, clock)
    p.delay(0)
    assert p.delay(10 * S) == pytest.approx(10.0)
    p.set_rate(4.0)
    assert p.delay(10 * S) == 0.0  # the new anchor: no catching up on the old schedule
    assert p.delay(12 * S) == pytest.approx(0.5)
    p.rebase()
    clock.now += 60.0  # a pause
    assert p.delay(12 * S) == 0.0
    assert p.delay(14 * S) == pytest.approx(0.5)


def test_rate_zero_never_waits_and_waits_within_the_tolerance_are_skipped():
    clock = FakeClock()
    assert Pacer(0.0, clock).delay(10**15) == 0.0
    p = Pacer(1.0, clock)
    p.delay(0)
    assert p.delay(round(0.8 * TOLERANCE_S * S)) == 0.0
    assert p.delay(round(2 * TOLERANCE_S * S)) == pytest.approx(2 * TOLERANCE_S)


def test_wait_until_due_waits_in_the_callers_slices_until_the_deadline_or_a_stop():
    clock = FakeClock()
    p = Pacer(1.0, clock)
    p.delay(0)
    slices = []

    def short_wait(seconds):  # returns early, as an executor does when a service request arrives
        slices.append(min(seconds, 0.3))
        clock.wait(slices[-1])

    p.wait_until_due(1 * S, short_wait, lambda: False)
    assert sum(slices) == pytest.approx(1.0, abs=TOLERANCE_S) and len(slices) == 4
    slices.clear()
    p.wait_until_due(5 * S, short_wait, lambda: len(slices) >= 2)
    assert len(slices) == 2 and clock.now < 100.0 + 5.0


def test_the_pacer_and_the_bag_file_writer_import_without_rclpy():
    code = ("import sys, bridge_monitor.ros.pacing, bridge_monitor.rosbag_io.split_writer; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# --- Backlog: how far the sync node lags a publisher -------------------------------------------------


def test_backlog_counts_what_was_published_and_not_reported_taken_per_topic():
    b = Backlog(limit=100, vehicles=2)
    imu1, laser1, imu2 = b.slot(1, "imu"), b.slot(1, "laser"), b.slot(2, "imu")
    assert len({imu1, laser1, imu2, b.slot(2, "odom")}) == 4
    assert b.behind() == 0 and not b.over()  # no report yet: nothing known, nothing waited for
    b.report(1, "imu", 0)
    b.report(1, "laser", 0)
    b.sent[imu1] += 150
    assert b.behind() == 150 and b.over()  # between reports the reader is taken to have taken nothing
    b.report(1, "imu", 120)
    assert b.behind() == 30 and not b.over() and b.caught_up()
    # one topic taken late while the vehicle's other keeps up: the per-topic lag says so
    b.sent[laser1] += 90
    b.sent[imu1] += 90
    b.report(1, "imu", 240)
    assert b.behind() == 90
    b.sent[imu2] += 70
    b.report(2, "imu", 10)  # first report of a topic after publishing began: taken as caught up then
    b.sent[imu2] += 60
    assert b.behind() == 90 and b.most == 150


def test_backlog_ignores_what_the_reader_had_before_and_survives_a_restart():
    b = Backlog(limit=100, vehicles=1)
    k = b.slot(1, "odom")
    b.report(1, "odom", 5000)  # counted from another publisher, or an earlier replay
    b.sent[k] += 80
    b.report(1, "odom", 5030)
    assert b.behind() == 50
    b.report(1, "odom", 3)  # the reader restarted: its count fell
    assert b.behind() == 0
    b.sent[k] += 40
    b.report(1, "odom", 13)
    assert b.behind() == 30


def test_backlog_waits_down_to_half_the_limit_and_ignores_other_topics():
    b = Backlog(limit=100, vehicles=1)
    k = b.slot(1, "laser")
    b.report(1, "laser", 0)
    b.sent[k] = 101
    assert b.over() and not b.caught_up()
    b.report(1, "laser", 50)  # 51 behind: under the limit, not yet back to half of it
    assert not b.over() and not b.caught_up()
    b.report(1, "laser", 51)
    assert b.caught_up()
    for vehicle, kind in ((7, "imu"), (0, "imu"), (1, "gps")):  # topics this publisher does not feed
        b.report(vehicle, kind, 0)
    assert b.behind() == 50
