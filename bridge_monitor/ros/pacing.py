"""Wall-clock pacing of a stamped stream (the simulator's and bag_replay's publishing loops).

A ``Pacer`` maps stream stamps [ns] to wall-clock deadlines: the first stamp after an anchor is
due at once, a later stamp ``t`` at ``anchor_wall + (t - anchor_stamp) / rate`` (``rate`` stamps
per wall second; 1 = real time). Changing the rate, or ``rebase()`` (after a pause), re-anchors
at the next stamp, so the stream never catches up on the time it was held. No rclpy here: the
caller's ``wait(seconds)`` serves its events meanwhile.
"""

from __future__ import annotations

import time
from collections.abc import Callable

#: A stamp this close to its deadline [s] is due (waits shorter than this cost more than they gain).
TOLERANCE_S = 0.0005


class Pacer:
    """Deadlines of stamps at ``rate`` x real time; ``rate`` 0 = as fast as possible."""

    def __init__(self, rate: float, clock: Callable[[], float] = time.monotonic):
        self.rate = float(rate)
        self.clock = clock
        self._anchor: tuple[float, int] | None = None  # (wall time [s], stamp [ns])

    def set_rate(self, rate: float) -> None:
        self.rate = float(rate)
        self._anchor = None

    def rebase(self) -> None:
        """Re-anchor at the next stamp (after a pause)."""
        self._anchor = None

    def delay(self, t_ns: int) -> float:
        """Wall time [s] until stamp ``t_ns`` is due; 0.0 when it is (within ``TOLERANCE_S``)."""
        if self.rate <= 0:
            return 0.0
        now = self.clock()
        if self._anchor is None:
            self._anchor = (now, t_ns)
        wall, origin = self._anchor
        ahead = wall + (t_ns - origin) / (self.rate * 1e9) - now
        return ahead if ahead > TOLERANCE_S else 0.0

    def wait_until_due(self, t_ns: int, wait: Callable[[float], None], stopped: Callable[[], bool]) -> None:
        """Call ``wait(seconds)`` until ``t_ns`` is due or ``stopped()``; ``wait`` may return early."""
        while not stopped():
            ahead = self.delay(t_ns)
            if ahead <= 0.0:
                return
            wait(ahead)


#: The sensor topics of a vehicle, in the order of their ``Backlog`` slots.
KINDS = ("imu", "laser", "odom")


class Backlog:
    """How many messages of each topic a reader (the sync node) has yet to take from a publisher.

    A reliable KEEP_LAST link loses the oldest samples once its reader is its depth behind on a topic, and DDS
    tells the writer nothing of it (a sample is acknowledged when it arrives, not when it is taken). The reader's
    own count of what it took (the sync node's ``received_<kind>`` per vehicle, in its /diagnostics) against what
    was published says how far behind it is, per topic: a node can take one topic late while it keeps up with a
    vehicle's other two, and it is that topic's queue that overflows (docs/reliability.md). The
    estimate is conservative: between two reports the reader is taken to have taken nothing more, so a publisher
    that waits while ``behind()`` exceeds ``limit`` never lets a topic fall more than ``limit`` (plus what it
    publishes between two looks) behind, and goes at most ``limit`` messages a topic per report period. What the
    reader counted before the first report, or lost in a restart (a count that falls), is taken as caught up at
    that moment. Topics are slots: ``slot(vehicle, kind)``; ``sent[slot]`` is the publisher's count.
    """

    def __init__(self, limit: int, vehicles: int):
        self.limit = int(limit)
        self.sent = [0] * ((vehicles + 1) * len(KINDS))
        self._taken: dict[int, int] = {}  # slot -> messages of this publisher the reader has taken
        self._base: dict[int, int] = {}  # slot -> received - sent when its count was taken as caught up
        self._last: dict[int, int] = {}
        self.most = 0  # the largest lag seen by behind()
        self.waited_s = 0.0  # wall time a publisher waited on this (its own bookkeeping)

    @staticmethod
    def slot(vehicle: int, kind: str) -> int:
        """The slot of ``vehicle``'s topic ``kind`` (vehicle 0: a topic of no vehicle, never reported)."""
        return vehicle * len(KINDS) + KINDS.index(kind)

    def report(self, vehicle: int, kind: str, received: int) -> None:
        """The reader's newest count of ``vehicle``'s ``kind`` messages (topics this publisher does not feed:
        ignored)."""
        if kind not in KINDS or not 0 < vehicle or (k := self.slot(vehicle, kind)) >= len(self.sent):
            return
        if k not in self._base or received < self._last[k]:
            self._base[k] = received - self.sent[k]
        self._last[k] = received
        self._taken[k] = received - self._base[k]

    def behind(self) -> int:
        """The most messages of one topic published and not reported taken (0 before any report)."""
        lag = max((self.sent[k] - taken for k, taken in self._taken.items()), default=0)
        self.most = max(self.most, lag)
        return lag

    def over(self) -> bool:
        return self.behind() > self.limit

    def caught_up(self) -> bool:
        """Back to half the limit: where a waiting publisher goes on (no wait-publish-wait chatter at the limit)."""
        return self.behind() <= self.limit // 2
