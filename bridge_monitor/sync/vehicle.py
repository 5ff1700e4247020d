"""One vehicle's state in the pass assembler: its channels' screens and resampler, its window's rows and state.

A plain record shared by the assembler's parts: ``channels.py`` keeps the channel fields (``ch``, ``align``,
``stats``, ``last_ns``, the pending faults), ``window.py`` the crossing fields (``state``, ``pre``, ``win``, the
crossing stamps), ``crossing.py`` reads both to run a pass.
"""

from __future__ import annotations

from collections import deque
from enum import IntEnum

import numpy as np

from bridge_monitor.pass_data import VehicleRecord, ns_to_seconds
from bridge_monitor.sync.faults import CHANNELS, Channel, VehicleStats
from bridge_monitor.sync.resampling import Aligner, Row

BEFORE = -(2**62)  # crossing_ns of a stream's first crossing (it began before the stream)
NEVER = -(2**63)  # prev_crossing_ns before a vehicle's second crossing


class State(IntEnum):
    """Where a vehicle is in a crossing (decided on its rows)."""

    APPROACH = 0  # before its window: rows kept for the extension; enters at bridge_start - margin
    ON = 1  # inside its window
    DONE = 2  # finished its window (or past it from the last crossing): waits for its route's restart
    SKIP = 3  # the rest of this crossing is not taken (the pass was dropped, or it joined inside the window)
    TAIL = 4  # beyond the window's end, taking the exit extension


class Window:
    """A vehicle's rows of the crossing in progress, one list per channel (integer-ns stamps)."""

    __slots__ = ("dist", "laser_range", "sf", "speed", "t")

    def __init__(self) -> None:
        self.t: list[int] = []
        self.sf: list[float] = []
        self.laser_range: list[float] = []
        self.dist: list[float] = []
        self.speed: list[float] = []

    def __len__(self) -> int:
        return len(self.t)

    def append(self, t: int, row: Row) -> None:
        self.t.append(t)
        self.sf.append(row.specific_force)
        self.laser_range.append(row.laser_range)
        self.dist.append(row.distance)
        self.speed.append(row.speed)

    def truncate(self, n: int) -> None:
        for x in (self.t, self.sf, self.laser_range, self.dist, self.speed):
            del x[n:]

    def clear(self) -> None:
        self.truncate(0)

    def record(self, origin_ns: int) -> VehicleRecord:
        """The rows as a VehicleRecord, stamps in seconds relative to ``origin_ns`` (exact float64)."""
        return VehicleRecord(
            stamps=ns_to_seconds(np.array(self.t, dtype=np.int64) - origin_ns),
            specific_force=np.array(self.sf, dtype=np.float64),
            laser_range=np.array(self.laser_range, dtype=np.float64),
            distance=np.array(self.dist, dtype=np.float64),
            speed=np.array(self.speed, dtype=np.float64),
        )


class Vehicle:
    """Vehicle ``index`` (1-based): frame ids resolved from ``frame_ids`` templates, rows from ``align``."""

    __slots__ = ("align", "backlog", "ch", "crossing_ns", "deferring", "done_seq", "end_ns", "epoch", "frames",
                 "index", "joined", "last_ns", "left_ns", "pending_events", "pending_gaps", "pre", "prev_crossing_ns",
                 "prev_dist", "reached", "row_ns", "state", "stats", "tail_len", "win")

    def __init__(self, index: int, frame_ids: dict[str, str], align: Aligner) -> None:
        self.index = index
        self.ch = {c: Channel() for c in CHANNELS}
        self.align = align
        self.done_seq = -1  # the pass in which this vehicle last completed its window
        self.epoch = 0  # the newest stream restart one of its channels restarted into (``Channel.epoch``)
        self.pre: deque[tuple[int, Row]] = deque()  # rows before the window, for the extension
        self.end_ns = 0  # stamp [ns] of the first row beyond the window's distance
        self.pending_gaps: list[tuple[str, int, int, int]] = []  # stamp gaps judged once the rows reach them
        self.pending_events: list[tuple[int, str]] = []  # (stamp, reason) of faulty samples, judged likewise
        self.backlog: deque[tuple[int, Row]] = deque()  # rows of the next crossing held for a lagging vehicle
        self.stats = VehicleStats()
        self.win = Window()
        self.frames = {k: f.format(i=index) for k, f in frame_ids.items()}
        self.reset()

    def reset(self) -> None:
        """A new stream: forget the crossing in progress."""
        self.crossing_ns = BEFORE  # stamp [ns] of the route restart that began its crossing
        self.prev_crossing_ns = NEVER  # the same for its crossing before
        self.reached = False  # a row at or past its window's start since its crossing began
        self.joined: float | None = None  # distance [m] of its first row when its stream began past the window
        self.state = State.APPROACH
        self.prev_dist: float | None = None
        self.last_ns: int | None = None  # newest stamp on any channel
        self.row_ns: int | None = None  # newest resampled row (rows lag the channels by the slowest one)
        self.left_ns: int | None = None  # its last row before its newest route restart
        self.pre.clear()
        self.pending_gaps.clear()
        self.pending_events.clear()
        self.backlog.clear()
        self.deferring = False
        self.tail_len: int | None = None  # rows up to the crop end, while the exit extension waits for vehicle 1
        self.win.clear()
