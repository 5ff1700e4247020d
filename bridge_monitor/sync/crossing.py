"""The convoy's crossing for the pass assembler: a pass from open to close, emitted as a ``PassData``.

A pass opens when the first vehicle enters its window and completes when every vehicle has left its
window. It is dropped, with a reason naming the vehicle and the fault, when a fault hits a vehicle that
takes part in it, when a vehicle falls silent (``faults.PassFaults``: no message for ``timeout`` of stream
time, and of wall time with a wall clock), or when a new crossing begins before it ended (offline; live the
next crossing's rows are held, at most ``buffer`` s, and taken when it ends). A pass holds one crossing of
every vehicle: for each, the one it is in after the route restart of the vehicle that opened the pass (in
the stream's first crossing, its first), until that vehicle restarts again (``crossing_of``). Passes whose
stamps reach 2**53 ns carry them relative to ``PassData.stamp_origin_ns``. ``Crossing`` is the ``Sink`` of
the cleaned channels (``channels.py``) and the ``PassRun`` of the windows (``window.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bridge_monitor.pass_data import PassData
from bridge_monitor.sync.channels import Channels
from bridge_monitor.sync.config import ConfigCell
from bridge_monitor.sync.faults import PassFaults, WallClock, s
from bridge_monitor.sync.resampling import Aligner, Row
from bridge_monitor.sync.vehicle import State, Vehicle
from bridge_monitor.sync.window import Windowing

_NS = 1_000_000_000
_EXACT_NS = 2**53  # integer ns exact in float64 below this
_SILENCE_EVERY_NS = 10_000_000  # stream time between silence checks
_APPROACH, _ON, _DONE, _SKIP, _TAIL = State
_OLDER, _SAME, _NEWER = -1, 0, 1  # a vehicle's crossing against the last pass's (crossing_of)


@dataclass
class PassOutcome:
    """One crossing: ``pass_data`` when complete and clean, else ``None`` with ``reason``."""

    sequence: int
    pass_data: PassData | None
    reason: str = ""
    vehicle: int | None = None  # the vehicle named in ``reason``
    faults: list[str] = field(default_factory=list)
    bridge_id: str = ""  # the route's bridge ("" = the only bridge)
    run_id: str = ""  # the assembler's run (PassData.run_id)

    @property
    def ok(self) -> bool:
        return self.pass_data is not None

    @property
    def name(self) -> str:
        """'pass 3' (the only bridge) or 'bridge A pass 3' (a route's bridge A)."""
        return f"bridge {self.bridge_id} pass {self.sequence}" if self.bridge_id else f"pass {self.sequence}"


class Crossing:
    """The passes of one bridge: builds the vehicles, their channels and windows, and runs each pass.

    Parameters
    ----------
    cell : ConfigCell
        Where every part reads the configuration (``cell.config``, an ``AssemblerConfig``).
    wall : WallClock or None
        The wall clock (the sync node's), None offline.
    outcomes, notices : list
        Shared with the facade: a ``PassOutcome`` appended as each crossing ends; stream notices.
    """

    def __init__(self, cell: ConfigCell, wall: WallClock | None, outcomes: list[PassOutcome],
                 notices: list[str]) -> None:
        c = cell.config
        self.cell = cell
        self.wall = wall
        self.outcomes = outcomes
        self.faults = PassFaults(wall=wall, cell=cell)
        self.vehicles = [Vehicle(i, dict(c.frame_ids), Aligner(c.gap_ns, c.buf_ns, c.laser_interpolation))
                         for i in range(1, c.vehicle_count + 1)]
        self.channels = Channels(cell, self.vehicles, self, notices, wall)
        self.windows = Windowing(cell, self.vehicles, self)
        self.sequence = 0  # crossings opened so far
        self.passes_ok = 0
        self.passes_dropped = 0
        self.is_open = False
        self._open_ns = 0
        self._open_epoch = 0  # the stream restart the open pass began after (channels.epoch)
        self._open_wall = 0
        self._crossing: tuple[int, Vehicle] | None = None  # the last pass's (crossing_ns, opener)
        self._now: int | None = None  # newest stamp from any vehicle
        self._checked: int | None = None
        self._replaying = self._again = False

    # --- Sink (the cleaned channels) -----------------------------------------------------------
    def row(self, v: Vehicle, t: int, row: Row) -> None:
        """One resampled row of ``v``: held while ``v`` defers the next crossing, else windowed."""
        if v.deferring:
            self._defer(v, t, row)
            return
        if v.pending_events or v.pending_gaps:
            self.channels.judge_to(v, t)
        self.windows.step(v, t, row)

    def event(self, v: Vehicle, text: str) -> None:
        if v.state == _ON or v.state == _TAIL or (self.is_open and v.state == _APPROACH):
            self.fault(v, text)

    def restarted(self, v: Vehicle, t: int, text: str, joins: bool) -> None:
        if self.is_open and not (joins and self._open_epoch == self.channels.epoch):
            self.fault(v, text)  # (a lagging channel joining the stream of the open pass leaves it be)
        last = self._crossing[1].last_ns if self._crossing else None
        if last is None or (self._crossing is not None and self._crossing[1] is v) \
                or abs(last - t) > self.cell.config.buf_ns:
            self._crossing = None  # the last pass's crossing was in the stream that ended (else: its opener
            # restarted first, and this vehicle's next crossing may still be that one)
        self._now = self._checked = None

    def resumed(self, v: Vehicle, t: int, last: int | None) -> None:
        """A vehicle heard of for the first time since the open pass began, over ``timeout`` after it began: it
        was missing from the pass (its topics are each in order, so nothing older can still come), whatever its
        samples' delivery delay; the pass ends now, naming it."""
        if not self.is_open or v.done_seq == self.sequence or (last is not None and last >= self._open_ns):
            return
        if t - self._open_ns > self.cell.config.timeout_ns:
            self.fault(v, self.faults.absent(self._open_ns, t))

    def newest(self, t: int) -> bool:
        if self._now is None or t > self._now:
            self._now = t
            return True
        return False

    def after_newest(self, t: int) -> None:
        if self._now == t and self.is_open and (self._checked is None or t - self._checked >= _SILENCE_EVERY_NS):
            self._checked = t
            self._check_silence(t)

    # --- PassRun (the windows) -----------------------------------------------------------------
    def route_restart(self, v: Vehicle) -> None:
        if self.is_open and v.done_seq == self.sequence and self.wall is None:
            # A new crossing starts before the last one ended. Offline (topics merged by stamp) that ends
            # it; live, a topic may lag, so the last one may still complete until this vehicle's window.
            self._fault_unfinished()

    def admit(self, v: Vehicle, t: int, row: Row, prev: float | None) -> bool:
        """``v`` joins the open pass when it is in that pass's crossing, opens a new one when it is in a later
        crossing, and skips a crossing whose pass is over."""
        rel = self._crossing_of(v, t)
        if rel != _NEWER and not (self.is_open and rel == _SAME):
            v.state = _SKIP  # an earlier crossing (its rows lag), or one whose pass was dropped
            return False
        if self.is_open and rel == _NEWER:  # a new crossing before the last one ended
            if self.wall is None:
                self._fault_unfinished()
            elif v.done_seq != self.sequence:
                # live, ``v`` itself is past the open pass without finishing it (its topics are each in order, so
                # nothing of that crossing is still to come from it): the pass ends now, naming it
                self.fault(v, self.faults.gone(v.left_ns, self._open_ns, v.crossing_ns))
                return self.admit(v, t, row, prev)  # against the pass the others' held rows may have opened
            else:  # live: another vehicle may lag on a topic; the last crossing waits
                v.prev_dist = prev
                v.deferring = True
                self._defer(v, t, row)
                return False
        return True

    def open(self, t: int, v: Vehicle) -> bool:
        if self.is_open:
            return False
        # A vehicle skipped before the window must cross in this pass; one beyond it (done, or skipped on the
        # bridge) still sends its last crossing's rows and joins at its route's restart.
        lo = self.cell.config.lo
        for u in self.vehicles:
            if u.state == _SKIP and (u.prev_dist is None or u.prev_dist < lo):
                u.state = _APPROACH
                u.pre.clear()
        self.sequence += 1
        self.is_open = True
        self._open_ns = t
        self._open_epoch = self.channels.epoch
        self._crossing = (v.crossing_ns, v)
        if self.wall is not None:
            self._open_wall = self.wall.now()
        self._checked = t
        return True

    def refuse_partial(self, opener: Vehicle) -> None:
        """A vehicle that joined the new pass's crossing past its window's start (a node started mid-crossing)
        cannot complete it: the pass is refused at once, naming it."""
        for u in self.vehicles:
            if u is not opener and u.joined is not None and self._crossing_of(u, u.crossing_ns) == _SAME:
                self.fault(u, self.windows.joined_text(u.joined))
                return

    def fault(self, v: Vehicle, text: str) -> None:
        if not self.is_open:
            return
        c = self.cell.config
        reason = f"vehicle_{v.index}: {text}"
        self.outcomes.append(PassOutcome(self.sequence, None, reason, v.index, [reason], c.bridge_id, c.run_id))
        self.passes_dropped += 1
        self.is_open = False
        for u in self.vehicles:  # skip the rest of this crossing (not the next one some have begun)
            if u.state != _DONE and u.done_seq != self.sequence:
                u.state = _SKIP
            u.tail_len = None
            u.win.clear()
        self._replay()

    def done(self, v: Vehicle) -> None:
        v.done_seq = self.sequence
        if self.is_open and all(u.done_seq == self.sequence for u in self.vehicles):
            self._complete()

    # --- the stream stopping -------------------------------------------------------------------
    def expire(self) -> None:
        """The stream stopped: drop an open pass, naming the first vehicle that has not finished."""
        if self.is_open:
            for v in self.vehicles:
                if v.done_seq != self.sequence:
                    self.fault(v, f"fell silent: the stream stopped after t={s(v.last_ns)} s")
                    return

    def node_silent(self, silent: list[tuple[int, int]]) -> None:
        """(vehicle, silence [ns]) of vehicles silent on the node's clock while others are heard
        (``faults.NodeSilence``): the open pass is dropped for the first of them that has not finished it."""
        if not self.is_open:
            return
        for i, quiet in silent:
            v = self.vehicles[i - 1]
            if v.done_seq != self.sequence:
                self.fault(v, self.faults.node_silence(v.last_ns, self._open_ns, quiet))
                return

    # --- internals ----------------------------------------------------------------------------
    def _crossing_of(self, v: Vehicle, t: int) -> int:
        """``v``'s crossing against the last pass opened: _OLDER (``v`` was in its window at ``t`` [ns], before
        the pass's crossing began), _SAME or _NEWER. Crossings are told apart by their route restarts' stamps:
        a pass's crossing is, for each vehicle, the one it is in after the opener's restart (or, in the
        stream's first crossing, its first), until the opener restarts again."""
        if self._crossing is None:
            return _NEWER
        begun, opener = self._crossing
        c = v.crossing_ns
        if t < begun:
            return _OLDER
        if v.prev_crossing_ns < begun and (opener.crossing_ns == begun or c < opener.crossing_ns):
            return _SAME
        return _NEWER

    def _fault_unfinished(self) -> None:
        """End the open pass, naming the first vehicle that has not finished it."""
        u = next(u for u in self.vehicles if u.done_seq != self.sequence)
        self.fault(u, self._unfinished(u))

    def _defer(self, v: Vehicle, t: int, row: Row) -> None:
        """Hold a row of ``v``'s next crossing until the open pass ends; after ``buffer`` s of rows the
        vehicle holding that pass up is at fault (its rows did not reach the end of its window)."""
        v.backlog.append((t, row))
        buf_ns = self.cell.config.buf_ns
        if t - v.backlog[0][0] <= buf_ns:
            return
        if not self.is_open:
            self._replay()
            return
        u = next(u for u in self.vehicles if u.done_seq != self.sequence)
        self.fault(u, f"the crossing did not end within buffer {buf_ns / _NS:g} s after vehicle_{v.index} "
                      f"began the next one: {self._unfinished(u)}")

    def _replay(self) -> None:
        """The open pass ended: rows held by ``_defer`` go through ``row`` again, in order per vehicle."""
        if self._replaying:
            self._again = True  # a pass ended during a replay: the outer loop goes round again
            return
        self._replaying = True
        try:
            self._again = True
            while self._again:
                self._again = False
                for v in self.vehicles:
                    if v.deferring:
                        self._replay_vehicle(v)
        finally:
            self._replaying = False

    def _replay_vehicle(self, v: Vehicle) -> None:
        rows = list(v.backlog)
        v.backlog.clear()
        v.deferring = False
        for k, (t, row) in enumerate(rows):
            self.row(v, t, row)
            if v.deferring:  # held again (a newer pass opened meanwhile): the rest waits behind it
                v.backlog.extend(rows[k + 1:])
                return

    def _unfinished(self, v: Vehicle) -> str:
        return self.faults.unfinished(v.ch, v.last_ns, v.row_ns, self._now, self._open_ns)

    def _check_silence(self, now: int) -> None:
        """Drop the open pass for the first vehicle that has not finished it and fell silent (``PassFaults``)."""
        for v in self.vehicles:
            if v.done_seq == self.sequence:
                continue
            why = self.faults.silence(v.ch, now, self._open_ns, self._open_wall)
            if why is not None:
                self.fault(v, why or self._unfinished(v))
                return

    def _complete(self) -> None:
        c = self.cell.config
        ends = [v.win.t[-1] for v in self.vehicles if v.win]
        lead = self.vehicles[0].win.t
        # Stamps below 2**53 ns are exact as float seconds; larger ones (epoch time) are made relative to
        # a whole second before the pass, carried as the pass's stamp_origin_ns.
        origin = 0 if not ends or max(ends) < _EXACT_NS or not lead else lead[0] // _NS * _NS
        recs = []
        for v in self.vehicles:
            recs.append(v.win.record(origin))
            v.win.clear()
        pd = PassData(tuple(recs), c.bridge_start, c.bridge_length, self.sequence, stamp_origin_ns=origin,
                      bridge_id=c.bridge_id, run_id=c.run_id)
        self.outcomes.append(PassOutcome(self.sequence, pd, bridge_id=c.bridge_id, run_id=c.run_id))
        self.passes_ok += 1
        self.is_open = False
        self._replay()



