"""Per-vehicle windowing for the pass assembler: each vehicle's state machine around the bridge, on its rows.

Vehicle ``i``'s window runs from its last row with tire-count distance < ``bridge_start - margin`` to its
first row with distance > ``bridge_start + bridge_length + margin`` (both included), widened by
``extension`` seconds of rows before it, and after it only when the estimator will fit that vehicle's
positions over samples beyond its crop (``estimation.needs_exit_extension``, decided from the samples up
to the crop end, as the estimator decides). A vehicle's odometry falling back below the window's start
is its route's restart: a new crossing. ``Windowing.step`` moves a vehicle through ``vehicle.State``
(APPROACH, ON, TAIL, DONE, SKIP) one row at a time; which pass a vehicle entering its window belongs to,
and what a fault does to the pass, are the crossing's (``PassRun``, ``crossing.py``).
"""

from __future__ import annotations

import bisect
from typing import Protocol

from bridge_monitor.estimation.pipeline import needs_exit_extension
from bridge_monitor.sync.config import ConfigCell
from bridge_monitor.sync.faults import s
from bridge_monitor.sync.resampling import Row
from bridge_monitor.sync.vehicle import State, Vehicle

_NS = 1_000_000_000
_APPROACH, _ON, _DONE, _SKIP, _TAIL = State  # module names for the per-row comparisons


class PassRun(Protocol):
    """The pass a vehicle's window belongs to (the crossing, ``crossing.Crossing``)."""

    def route_restart(self, v: Vehicle) -> None:
        """``v``'s route restarted (before its crossing stamps move on)."""

    def admit(self, v: Vehicle, t: int, row: Row, prev: float | None) -> bool:
        """``v`` reaches its window at ``t`` [ns]: True when it takes part (a pass open or to open)."""

    def open(self, t: int, v: Vehicle) -> bool:
        """Open a pass at ``t`` [ns] with ``v`` the opener unless one is open: True when opened."""

    def refuse_partial(self, opener: Vehicle) -> None:
        """Refuse the pass just opened when a vehicle joined its crossing past the window's start."""

    def fault(self, v: Vehicle, text: str) -> None:
        """Drop the open pass, naming ``v``."""

    def event(self, v: Vehicle, text: str) -> None:
        """A fault of ``v``: the open pass dropped when ``v`` takes part in it."""

    def done(self, v: Vehicle) -> None:
        """``v`` finished its window (the pass completes when every vehicle has)."""


class Windowing:
    """The windows of every vehicle (geometry from ``cell.config``; see the module docstring)."""

    def __init__(self, cell: ConfigCell, vehicles: list[Vehicle], run: PassRun) -> None:
        self.cell = cell
        self.vehicles = vehicles
        self.run = run
        self.undecided = False  # some vehicle's exit extension waits for vehicle 1's rows

    def step(self, v: Vehicle, t: int, row: Row) -> None:
        """One resampled row of ``v`` (stamp ``t`` [ns]): its state in the crossing, its window."""
        c = self.cell.config
        last_row = v.row_ns
        v.row_ns = t
        dist = row.distance
        prev = v.prev_dist
        v.prev_dist = dist
        if (prev is None or dist < prev) and dist < c.lo and v.state in (_DONE, _SKIP, _APPROACH):
            v.left_ns = last_row
            self._route_restart(v, t, row)
            return
        if dist >= c.lo:
            v.reached = True
        jump = None
        if prev is not None:
            step = dist - prev
            if step > c.max_odom_step or step < 0:
                v.stats.odom_jumps += 1
                jump = f"odometry jump {step:+.3f} m ({prev:.3f} -> {dist:.3f} m) at t={s(t)} s"
        if v.state == _APPROACH and not self._approach(v, t, row, prev):
            return
        if jump is not None:
            self.run.event(v, jump)
        self._window_row(v, t, row)
        if self.undecided and v.index == 1 and self._lead_ready():
            self._decide_tails()

    def joined_text(self, dist: float) -> str:
        """Why a vehicle whose stream began at ``dist`` [m], past its window's start, cannot complete it."""
        c = self.cell.config
        where = "inside" if dist <= c.hi else "beyond"
        return (f"joined the crossing at {dist:.3f} m, {where} the window [{c.lo:.3f}, {c.hi:.3f}] m "
                f"(no sample before it)")

    def _route_restart(self, v: Vehicle, t: int, row: Row) -> None:
        """``v``'s odometry fell back below the window: a new crossing (once it had reached the window)."""
        self.run.route_restart(v)
        if v.reached:
            v.prev_crossing_ns, v.crossing_ns = v.crossing_ns, t
            v.reached = False
            v.joined = None
        v.state = _APPROACH  # the route restarted: a new crossing
        v.pre.clear()
        v.pre.append((t, row))

    def _approach(self, v: Vehicle, t: int, row: Row, prev: float | None) -> bool:
        """A row before ``v``'s window: kept for the extension, or the window entered. False: the row is
        not taken (``v`` joined this crossing past its window's start, or holds the next crossing back)."""
        c = self.cell.config
        dist = row.distance
        if dist < c.lo:
            pre = v.pre
            pre.append((t, row))
            while pre[0][0] < t - c.keep_ns:
                pre.popleft()
            return True
        if not v.pre:  # the stream starts past the window's start: no sample before it
            if v.joined is None:
                v.joined = dist
            if dist > c.hi:
                return False  # past the bridge: it takes part from its route's restart on
            v.state = _SKIP
            self.run.fault(v, self.joined_text(dist))
            return False
        if not self.run.admit(v, t, row, prev):
            return False
        v.state = _ON
        v.win.clear()
        opened = self.run.open(t, v)
        if v.pre:  # the sample before the window and ``extension`` s before it
            first = v.pre[-1][0] - c.ext_ns
            for tp, rp in v.pre:
                if tp >= first:
                    v.win.append(tp, rp)
        v.pre.clear()
        if opened:
            self.run.refuse_partial(v)
        return True

    def _window_row(self, v: Vehicle, t: int, row: Row) -> None:
        """A row of ``v`` in (or past) its window: appended, the window's end and exit extension decided."""
        c = self.cell.config
        if v.state == _TAIL and t - v.end_ns > c.ext_ns and v.tail_len is None:
            self._finish(v)
        elif v.state == _ON or v.state == _TAIL:
            if t - v.win.t[0] > c.max_win_ns:
                self.run.fault(v, f"window longer than max_window {c.max_win_ns / _NS:g} s at t={s(t)} s "
                                  f"(the convoy stopped on the bridge?)")
                return
            v.win.append(t, row)
            if v.state == _ON and row.distance > c.hi:
                self._leave(v, t)
        elif v.state == _SKIP and row.distance > c.hi:
            v.state = _DONE

    def _leave(self, v: Vehicle, t: int) -> None:
        """``v``'s first row beyond its window: done, or the exit extension taken (TAIL) when needed."""
        v.state = _TAIL
        v.end_ns = t
        if self.cell.config.extension == 0:
            self._finish(v)
        elif not self._lead_ready():  # vehicle 1's rows lag: decide when they reach its crop start
            v.tail_len = len(v.win)
            self.undecided = True
        elif not self._needs_tail(v, len(v.win)):
            self._finish(v)

    def _lead_ready(self) -> bool:
        """Vehicle 1's window reaches its crop start, which sets the estimator's clock (needs_exit_extension)."""
        d = self.vehicles[0].win.dist
        return bool(d) and d[-1] >= self.cell.config.crop_lo

    def _decide_tails(self) -> None:
        """Vehicles that left their window before vehicle 1's rows reached its crop start: the exit
        extension decided now on their rows up to the crop end, as it would have been then."""
        self.undecided = False
        for u in self.vehicles:
            n = u.tail_len
            if n is None:
                continue
            u.tail_len = None
            if self._needs_tail(u, n):
                n = bisect.bisect_right(u.win.t, u.end_ns + self.cell.config.ext_ns)
                if n == len(u.win):
                    continue  # the extension is not complete yet: the TAIL rule ends it
            u.win.truncate(n)
            self._finish(u)

    def _needs_tail(self, v: Vehicle, n: int) -> bool:
        lead = self.vehicles[0]
        if not lead.win:
            return True  # vehicle 1 has no window: the pass fails anyway
        c = self.cell.config
        try:
            return needs_exit_extension(c.estimator_config, c.bridge_start, c.bridge_length,
                                        lead.win.t, lead.win.dist, v.win.t[:n], v.win.dist[:n])
        except ValueError:  # e.g. too few samples for the spline: the estimator refuses the pass
            return True

    def _finish(self, v: Vehicle) -> None:
        v.state = _DONE
        self.run.done(v)
