"""Per-channel cleaning for the pass assembler: each sample screened, then resampled onto its vehicle's IMU clock.

``Channels.add`` takes one sample of a vehicle's channel (``imu``, ``laser``, ``odom``): its frame id is
checked, the rate bound applied (``max_rate``), its stamp screened (``faults.Channel``: a stamp jump held
until confirmed as a new stream time or refused; duplicate, late and backwards stamps; NaN and infinite
values; stamp gaps against the learnt period), and the accepted sample resampled at the vehicle's IMU
stamps (``resampling.Aligner``). What comes out goes to a ``Sink`` (the crossing, ``crossing.py``): rows,
faults judged now (``event``), a confirmed restart, and the newest stamp of the stream. Faulty samples and
stamp gaps that the vehicle's rows have not reached yet wait on the vehicle and are judged by
``judge_to`` when its rows reach them, in the state the rows give there.
"""

from __future__ import annotations

from typing import Protocol

from bridge_monitor.errors import InputError
from bridge_monitor.sync.config import ConfigCell
from bridge_monitor.sync.faults import Channel, Found, WallClock, bad_value, refused_text, s
from bridge_monitor.sync.resampling import Row
from bridge_monitor.sync.vehicle import State, Vehicle

_NS = 1_000_000_000
_PENDING = 16  # stamp gaps (and faulty samples) waiting for the rows of their vehicle (beyond: judged at once)
_APPROACH, _DONE, _SKIP = State.APPROACH, State.DONE, State.SKIP


class Sink(Protocol):
    """What the cleaned channels feed (the crossing, ``crossing.Crossing``)."""

    def row(self, v: Vehicle, t: int, row: Row) -> None:
        """A resampled row of ``v`` at IMU stamp ``t`` [ns]."""

    def event(self, v: Vehicle, text: str) -> None:
        """A fault of ``v`` judged now (it drops the open pass when ``v`` takes part in it)."""

    def restarted(self, v: Vehicle, t: int, text: str, joins: bool) -> None:
        """``v``'s channel restarted at ``t`` [ns] (its state is reset after this call); ``joins``: into the
        stream another channel already restarted into (``Channels.epoch``), as a lagging topic does."""

    def resumed(self, v: Vehicle, t: int, last: int | None) -> None:
        """``v``'s accepted stamp ``t`` [ns] follows its newest ``last`` (None: its first) by over ``timeout``."""

    def newest(self, t: int) -> bool:
        """An accepted stamp ``t`` [ns]: True when it is the newest of the stream."""

    def after_newest(self, t: int) -> None:
        """The newest stamp ``t`` [ns] went through the resampler (the silence check)."""


class Channels:
    """The channels of every vehicle: ``add`` a sample, ``judge_to`` a vehicle's pending faults at its rows."""

    def __init__(self, cell: ConfigCell, vehicles: list[Vehicle], sink: Sink, notices: list[str],
                 wall: WallClock | None) -> None:
        self.cell = cell
        self.vehicles = vehicles
        self.sink = sink
        self.notices = notices  # shared with the facade: stream events worth a warning
        self.wall = wall
        self.epoch = 0  # stream restarts so far: the channels that restarted into the newest carry its number
        self._epoch_t: int | None = None  # the newest restart's first stamp [ns]

    def vehicle(self, i: int) -> Vehicle:
        """Vehicle ``i`` (1-based), or an InputError."""
        if not 1 <= i <= len(self.vehicles):
            raise InputError(f"vehicle {i} is outside 1..{len(self.vehicles)}")
        return self.vehicles[i - 1]

    def add(self, vehicle: int, kind: str, t: int, frame_id: str, value: float, speed: float | None) -> None:
        """One sample of ``vehicle``'s channel ``kind`` at stamp ``t`` [ns] (``speed``: odometry only)."""
        vs = self.vehicles
        v = vs[vehicle - 1] if 1 <= vehicle <= len(vs) else self.vehicle(vehicle)
        v.stats.received += 1
        if frame_id != v.frames[kind]:
            self.bad_frame(v, kind, f"frame_id {frame_id!r}", v.frames[kind], t)
            return
        c = self.cell.config
        ch = v.ch[kind]
        last = ch.last
        if c.max_rate is not None and self._flooded(v, kind, ch, t, c.max_rate):
            return
        jump = c.jump_ns
        if last is None or (not ch.held and -jump <= t - last <= jump) \
                or self._screen(v, kind, ch, t, value, speed):
            self._accept(v, kind, ch, t, value, speed)

    def add_odom(self, vehicle: int, t: int, frame_id: str, child_frame_id: str, distance: float,
                 speed: float) -> None:
        """One odometry sample: its child frame checked, then as ``add``."""
        v = self.vehicle(vehicle)
        if child_frame_id != v.frames["child"]:
            v.stats.received += 1
            self.bad_frame(v, "odom", f"child_frame_id {child_frame_id!r}", v.frames["child"], t)
            return
        self.add(vehicle, "odom", t, frame_id, distance, speed)

    def bad_frame(self, v: Vehicle, kind: str, got: str, expected: str, t: int) -> None:
        convoy = self.cell.config.convoy_id
        if convoy and got.endswith(expected[len(convoy):] + "'"):
            found = Found("foreign", f"foreign sample on {kind}: {got} is not convoy {convoy!r}'s")
        else:
            found = Found("bad_frame", f"unexpected {got} on {kind} (expected {expected!r})")
        if v.last_ns is not None and abs(t - v.last_ns) <= self.cell.config.jump_ns:
            self._found_at(v, t, found)  # judged at its stamp, as a faulty sample of the stream
        else:
            self.found(v, found)

    def found(self, v: Vehicle, found: Found) -> None:
        """A fault counted and judged now."""
        v.stats.add(found)
        self.sink.event(v, found.text)

    def _found_at(self, v: Vehicle, t: int, found: Found) -> None:
        """A faulty sample at ``t``: counted now, judged once ``v``'s rows reach ``t`` (in the state they give
        there, as stamp gaps are), so that a lagging channel or rows held for the next crossing do not put
        it on another crossing's pass. Beyond ``_PENDING`` waiting, the oldest is judged at once."""
        v.stats.add(found)
        if not v.deferring and (v.row_ns is None or v.row_ns >= t):
            self.sink.event(v, found.text)
            return
        v.pending_events.append((t, found.text))
        if len(v.pending_events) > _PENDING:
            self.sink.event(v, v.pending_events.pop(0)[1])

    def _flooded(self, v: Vehicle, kind: str, ch: Channel, t: int, max_rate: float) -> bool:
        """More than ``max_rate`` samples received in one second of the channel's stream time
        (``Channel.flooded``): the rest of that second is dropped and counted, with a notice, and the pass in
        progress is dropped; nothing of it is kept, so memory stays bounded."""
        if not ch.flooded(t, self.cell.config.jump_ns, max_rate):
            return False
        text = (f"flood on {kind}: more than max_rate {max_rate:g} samples in the second of stream time "
                f"from t={s(ch.rate_sec * _NS)} s; the rest of it is dropped")
        if ch.rate_n == int(max_rate) + 1:
            self.notices.append(f"vehicle_{v.index}: {text}")
        self.found(v, Found("flood", text))  # drops the pass in progress (once: it is then closed)
        return True

    def _screen(self, v: Vehicle, kind: str, ch: Channel, t: int, value: float, speed: float | None) -> bool:
        """True for a sample within ``stamp_jump`` of its channel's newest (``Channel.screen``); samples held
        beyond it are refused, or added once confirmed as a new stream time (a restart when backwards)."""
        last = ch.last
        assert last is not None  # only called past the channel's first sample
        take, refused, confirmed = ch.screen(t, (value, speed), self.cell.config.jump_ns)
        for held in refused:
            self.found(v, refused_text(kind, held[0], last))
        if confirmed:
            if t < last:
                self._restart(v, kind, ch, confirmed[0][0])
            for x in confirmed:
                self._accept(v, kind, ch, *x)
        return take

    def _restart(self, v: Vehicle, kind: str, ch: Channel, t: int) -> None:
        """A confirmed restart at ``t``. The topics of a restarted run arrive on their own: live, one may still
        deliver the old run's samples after the others began the new one (measured under load: the pass after
        the restart lost). A channel restarting to within ``stamp_jump`` of the newest restart's first stamp,
        from before it, joins that stream: it does not drop the pass opened in it. The vehicle's channels still
        in the old stream are emptied, and their samples ignored until they restart too, so that no row mixes
        the two runs."""
        v.stats.restarts += 1
        epoch_t = self._epoch_t
        joins = ch.epoch < self.epoch and epoch_t is not None and abs(t - epoch_t) <= self.cell.config.jump_ns
        if not joins:
            self.epoch += 1
            self._epoch_t = t
        ch.epoch = v.epoch = self.epoch
        text = (f"stamps restarted on {kind}: t={s(t)} s after {s(ch.last)} s (a new run, a bag loop or a "
                f"clock jump back); a new stream begins")
        self.notices.append(f"vehicle_{v.index}: {text}")
        self.sink.restarted(v, t, text, joins)
        ch.forget()
        v.reset()
        for other, och in v.ch.items():
            if other == kind or och.epoch < ch.epoch:
                v.align.reset(other)

    def _accept(self, v: Vehicle, kind: str, ch: Channel, t: int, value: float, speed: float | None) -> None:
        if ch.epoch != v.epoch:  # the old run's leftover on a lagging topic (``_restart``)
            ch.last = t
            return
        found = ch.order(t, kind)
        if found is not None:
            self._found_at(v, t, found)
            return
        found = bad_value(kind, t, value, speed)
        if found is not None:
            self._found_at(v, t, found)
            ch.last = t
            return
        gap = ch.gap(t)
        if gap is not None:
            self._check_gap(v, kind, *gap)
        ch.last = t
        if self.wall is not None:
            ch.wall = self.wall.now()
        last = v.last_ns
        if last is None or t > last:
            if last is None or t - last > self.cell.config.timeout_ns:
                self.sink.resumed(v, t, last)  # the vehicle's own stamps show a silence: judged at once
            v.last_ns = t
        sink = self.sink
        newest = sink.newest(t)
        self._align(v, kind, t, value, speed)
        if newest:
            sink.after_newest(t)

    def _align(self, v: Vehicle, kind: str, t: int, value: float, speed: float | None) -> None:
        """Resample at the IMU stamps; the rows ready go to the sink."""
        al = v.align
        over = al.overflow
        ready = al.add(kind, t, value, speed)
        if al.overflow != over:
            self.found(v, Found("overflow", f"{al.overflow - over} {kind} sample(s) dropped at t={s(t)} s: its "
                                f"other channels are more than buffer {self.cell.config.buf_ns / _NS:g} s behind",
                                al.overflow - over))
        if ready:
            rows, issues = al.rows()
            for text in issues:
                self.found(v, Found("gaps", text))
            row = self.sink.row
            for tr, r in rows:
                row(v, tr, r)

    def _check_gap(self, v: Vehicle, kind: str, last: int, t: int, n: int) -> None:
        gap = (kind, last, t, n)
        if v.row_ns is None or v.row_ns >= last:
            self._judge_events(v, t)  # a faulty sample in the gap explains it
            self._judge_gap(v, *gap)
            return
        # The rows lag this channel (another channel of the vehicle lags): whether the gap is a pause
        # between crossings depends on the vehicle's state at the gap, known once the rows reach it.
        v.pending_gaps.append(gap)
        if len(v.pending_gaps) > _PENDING:
            self._judge_gap(v, *v.pending_gaps.pop(0))

    def _judge_gap(self, v: Vehicle, kind: str, last: int, t: int, n: int) -> None:
        timeout_ns = self.cell.config.timeout_ns
        if v.state in (_DONE, _SKIP) or (t - last > timeout_ns and v.state == _APPROACH):
            return  # a pause between crossings: nothing lost
        self.found(v, v.ch[kind].lost(kind, last, t, n, timeout_ns))

    def _judge_events(self, v: Vehicle, t: int) -> None:
        """Judge the faulty samples up to ``t`` (``_found_at``)."""
        pending = v.pending_events
        while pending and pending[0][0] <= t:
            self.sink.event(v, pending.pop(0)[1])

    def judge_to(self, v: Vehicle, t: int) -> None:
        """``v``'s row at ``t`` [ns] is next: judge its faulty samples up to ``t`` first (one may explain a gap),
        then the stamp gaps that began before ``t``, in the state the rows give there."""
        if v.pending_events:
            self._judge_events(v, t)
        pending = v.pending_gaps
        while pending and pending[0][1] < t:
            self._judge_gap(v, *pending.pop(0))
