"""Fault detection for the PassAssembler: the channel screens (``channels.py``), the pass rules (``crossing.py``).

Per channel (``Channel``): the stamp screen (a stamp more than ``stamp_jump`` from the newest is held;
``_CONFIRM`` in order are a new stream time, a single one is refused), the rate bound (``max_rate``
samples per second of stream time), the order of stamps (duplicate, late: inside an earlier gap,
backwards), NaN and infinite values and stamp gaps against the period learnt from the stream. Per
vehicle (``PassFaults``): silence (no message for ``timeout`` of stream time, and of wall time with a wall
clock) and why a vehicle has not finished a pass (missing, silent, or behind the convoy); ``NodeSilence``: each
vehicle's silence on the node's own clock, judged at the node's ticks without waiting for any message. Each check
returns what it found (a counter name and a text); the assembler counts it and drops the pass in
progress when the vehicle takes part in it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

CHANNELS = ("imu", "laser", "odom")
_NAMES = {"imu": "specific_force", "laser": "laser range", "odom": "odometry"}
_NS = 1_000_000_000
_CONFIRM = 4  # consecutive samples beyond a stamp jump that make it a new stream time
_RATE_SECONDS = 4  # seconds of stream time a channel's flood count keeps side by side (Channel.flooded)
_STALL_NS = 100_000_000  # nothing received for this long [wall ns]: a stall, not silence
#: Live, how long [ns] a vehicle or a channel must stay unheard before that alone drops a pass (the stamps' own
#: evidence, a gap once its samples come, drops it at once). A reliable DDS link repairs a lost sample at the
#: writer's next heartbeat (every 3 s by default in Fast DDS) and holds the topic's later samples until then, and
#: a loaded node takes its queued topics in bursts: a vehicle can go unheard for seconds while its samples are on
#: their way. Its silence is reported at ``timeout`` all the same (``NodeSilence``: the node's vehicle status).
DELIVERY_HOLD_NS = 5_000_000_000
_GAPS_KEPT = 16  # recent stamp gaps per channel, for telling late samples from backwards ones


def delivery_hold_ns(timeout_ns: int) -> int:
    """Live, the unheard time [ns] that alone drops a pass: ``timeout``, at least ``DELIVERY_HOLD_NS``."""
    return max(timeout_ns, DELIVERY_HOLD_NS)


def _counter(doc: str) -> Any:
    return field(default=0, metadata={"doc": doc})


@dataclass
class VehicleStats:
    """Cumulative counters of one vehicle (all channels), as reported on /diagnostics."""

    received: int = _counter("messages received")
    lost: int = _counter("samples missing from a gap in the stamps (> 1.5 periods)")
    late: int = _counter("samples whose stamp falls in an earlier gap")
    duplicate: int = _counter("stamps equal to the newest")
    backwards: int = _counter("stamps before the newest, in no earlier gap")
    nan: int = _counter("NaN or infinite values")
    odom_jumps: int = _counter("odometry steps > max_odom_step or backwards inside the window")
    bad_frame: int = _counter("messages on an unexpected frame_id")
    future: int = _counter("isolated stamps more than stamp_jump ahead of their channel: refused")
    foreign: int = _counter("isolated stamps more than stamp_jump behind (another stream on the topic)")
    restarts: int = _counter("confirmed stamp restarts of a channel (a new run, a bag loop, a clock jump back)")
    gaps: int = _counter("IMU samples not resampled: another channel's samples around them too far apart")
    overflow: int = _counter("samples dropped at the buffer bound (a channel more than buffer s behind)")
    flood: int = _counter("samples dropped beyond max_rate per second of stream time")

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)

    @property
    def faulty(self) -> int:
        """Samples counted as faulty (restarts are events, not faulty samples)."""
        return sum(v for k, v in self.__dict__.items() if k not in ("received", "restarts"))

    def add(self, found: Found) -> None:
        if found.counter:
            setattr(self, found.counter, getattr(self, found.counter) + found.n)


def s(ns) -> str:
    """A stamp [ns] as seconds for a reason text ('?' when unknown)."""
    return "?" if ns is None else f"{ns / _NS:.3f}"


@dataclass
class Found:
    """A fault found by a check: the VehicleStats counter to add ``n`` to (or "") and the reason text."""

    counter: str
    text: str
    n: int = 1


class Channel:
    """One channel's stamp state: newest stamp, learnt period, recent gaps, samples held at a stamp jump."""

    __slots__ = ("epoch", "gaps", "held", "last", "period", "rate_n", "rate_sec", "rates", "wall")

    def __init__(self) -> None:
        self.last: int | None = None  # newest accepted stamp [ns]
        self.wall: int | None = None  # active wall time [ns] when it arrived
        self.period: int | None = None  # nominal period learnt from the stream [ns]
        self.gaps: list[tuple[int, int]] = []  # recent (lo, hi) gaps, exclusive
        self.held: list[tuple] = []  # samples beyond a stamp jump, held until confirmed or refused
        self.rates: dict[int, int] = {}  # second of stream time -> samples received in it (the newest _RATE_SECONDS)
        self.rate_sec = -1  # the second counted last
        self.rate_n = 0  # samples received in it
        self.epoch = 0  # the stream restart it restarted into last (``channels.Channels.epoch``)

    def forget(self) -> None:
        """A new stream on this channel (a confirmed restart)."""
        self.last = self.wall = self.period = None
        self.gaps.clear()

    def flooded(self, t: int, jump_ns: int, max_rate: float) -> bool:
        """Count ``t`` in its second of stream time: True beyond ``max_rate`` in it.

        A stamp's second is counted when it is counted already or the stamp is within ``jump_ns`` of the newest
        (or the channel has none, as after a restart); any other stamp counts to the second counted last, so
        stray stamps flood one second rather than none. The newest ``_RATE_SECONDS`` seconds are counted side
        by side: two writers on one topic whose stamps lie seconds apart (a flood beside a stream that lags,
        measured under load) make every switch a restart, and one count begun anew at each never saw the flood."""
        sec, last, rates = t // _NS, self.last, self.rates
        if sec not in rates:
            if last is not None and not -jump_ns <= t - last <= jump_ns and self.rate_sec in rates:
                sec = self.rate_sec
            else:
                n = rates.get(self.rate_sec, 0)
                if n > max_rate or (self.period is not None and self.period * n < _NS // 2):
                    self.period = None  # learnt from a flood (shorter than the last second's rate): learnt again
                rates[sec] = 0
                if len(rates) > _RATE_SECONDS:
                    del rates[next(iter(rates))]  # the second begun first
        n = rates[sec] + 1
        rates[sec] = self.rate_n = n
        self.rate_sec = sec
        return n > max_rate

    def screen(self, t: int, sample: tuple, jump_ns: int) -> tuple[bool, list[tuple], list[tuple]]:
        """(take ``t`` now, samples refused, samples confirmed as a new stream time). A sample within
        ``jump_ns`` of the newest is taken; one beyond it is held: ``_CONFIRM`` consecutive such samples in
        order are a new stream time (a restart when backwards, a pause when forwards); a held sample
        followed by any other is refused. Confirmed samples are returned for the caller to add in order.
        Only called past the channel's first sample."""
        last = self.last
        assert last is not None
        d = t - last
        refused: list[tuple] = []
        if -jump_ns <= d <= jump_ns:
            refused, self.held = self.held, []
            return True, refused, []
        held = self.held
        if held and ((held[-1][0] > last) != (d > 0) or not 0 < t - held[-1][0] <= jump_ns):
            refused, held = held, []
        held.append((t, *sample))
        self.held = held
        if len(held) < _CONFIRM:
            return False, refused, []
        self.held = []
        return False, refused, held

    def order(self, t: int, kind: str) -> Found | None:
        """A stamp not after the newest: duplicate, late (inside an earlier gap) or backwards."""
        last = self.last
        if last is None or t > last:
            return None
        if t == last:
            return Found("duplicate", f"duplicate stamp t={s(t)} s on {kind}")
        if any(lo < t < hi for lo, hi in self.gaps):
            return Found("late", f"late sample t={s(t)} s on {kind} (newest {s(last)} s)")
        return Found("backwards", f"stamp went backwards on {kind}: t={s(t)} s after {s(last)} s")

    def gap(self, t: int) -> tuple[int, int, int] | None:
        """Learn the period from the stamp step to ``t`` (after the newest); a step beyond 1.5 periods is a
        gap: (newest stamp, ``t``, samples missing), for the caller to judge in the vehicle's state."""
        last, p = self.last, self.period
        if last is None:
            return None
        d = t - last
        if p is not None and p <= d <= p + (p >> 1):
            return None
        if p is None or d < p:
            self.period = p = d if p is None or d > p // 2 else p
        if d > p + (p >> 1):
            return last, t, max(1, round(d / p) - 1)
        return None

    def lost(self, kind: str, last: int, t: int, n: int, timeout_ns: int | None = None) -> Found:
        """A gap judged inside a crossing: its samples are lost (and a later stamp inside it is late). A gap
        longer than ``timeout_ns`` is a silence, so named (as the silence rule would, had its wall time come
        before the channel's next message)."""
        self.gaps.append((last, t))
        del self.gaps[:-_GAPS_KEPT]
        text = f"{n} {kind} sample(s) lost between t={s(last)} s and {s(t)} s"
        if timeout_ns is not None and t - last > timeout_ns:
            text = f"fell silent on {kind}: {text}"
        return Found("lost", text, n)


def refused_text(kind: str, t: int, last: int) -> Found:
    """A held sample refused: ahead of the stream (future) or behind it (foreign)."""
    if t > last:
        return Found("future", f"stamp t={s(t)} s on {kind} is {(t - last) / _NS:.3f} s ahead of the "
                               f"stream (newest {s(last)} s): refused")
    return Found("foreign", f"foreign sample on {kind}: t={s(t)} s is {(last - t) / _NS:.3f} s behind "
                            f"the stream (another stream on the topic?)")


def bad_value(kind: str, t: int, value: float, speed: float | None) -> Found | None:
    """NaN or infinite values (a laser's +-inf is REP-117's no return: carried as a missing sample)."""
    finite = math.isfinite(value) or (kind == "laser" and math.isinf(value))
    if finite and (speed is None or math.isfinite(speed)):
        return None
    what = "NaN" if value != value or speed != speed else "infinite"
    return Found("nan", f"{what} {_NAMES[kind]} at t={s(t)} s")


def _newest(c: Channel) -> int:
    """A channel's newest stamp [ns], -1 before its first."""
    last = c.last
    return -1 if last is None else last


class WallClock:
    """The wall clock [ns] less the time this process received nothing at all for over _STALL_NS (a stall
    of the process or of the whole stream is not a channel falling silent; the node's watchdog sees a
    stream that stops)."""

    def __init__(self, clock: Callable[[], int]):
        self._clock = clock
        self._prev = clock()
        self._stalled = 0

    def now(self) -> int:
        w = self._clock()
        if w - self._prev > _STALL_NS:
            self._stalled += w - self._prev
        self._prev = w
        return w - self._stalled


class NodeSilence:
    """Each vehicle's silence on the node's clock [ns], judged at the node's ticks (no sample needed).

    The node calls ``tick(now, counts)`` periodically with its clock reading and every vehicle's count of
    messages received; a vehicle is heard at a tick when its count changed since the last one. Which clock is
    the node's: its steady clock, or with ``use_sim_time`` its ROS clock (``/clock``), so that a paused replay
    (the clock stands still) times nothing out and a replay at rate r is judged in replayed seconds. A clock
    going back (a replayed bag looping) and a stall of the node (``restart``) start every silence again: time
    the node did not see cannot be held against a vehicle. After a stall of S the node works through S of queued
    samples, topic by topic; a vehicle not heard since is given S more (``grace``) before it counts as silent, so
    the vehicle whose backlog comes last is not named for it.
    """

    def __init__(self, vehicle_count: int) -> None:
        self.counts = [-1] * vehicle_count
        self.heard: list[int | None] = [None] * vehicle_count  # reading of the tick it was last heard at
        self.now: int | None = None
        self.owed = [0] * vehicle_count  # the last stall's length [ns], until the vehicle is heard again

    def restart(self, stall_ns: int = 0) -> None:
        """Forget when each vehicle was last heard (from the next tick on, silences count again from it); after a
        stall of ``stall_ns`` [ns] of the node, each vehicle's grace is that long until it is heard again."""
        self.heard = [None] * len(self.heard)
        self.owed = [max(0, stall_ns)] * len(self.heard)

    def grace(self, i: int) -> int:
        """Time [ns] added to ``timeout`` for vehicle ``i`` (0-based): the last stall's length until it was heard
        after it, else 0."""
        return self.owed[i]

    def tick(self, now: int, counts: list[int]) -> list[int]:
        """Silence of each vehicle at ``now`` [ns]: clock time since the tick it was last heard at (0 when
        heard since the last tick). ``counts``: messages received per vehicle, shape (vehicle_count,)."""
        if self.now is not None and now < self.now:
            self.restart()
        self.now = now
        out = []
        for i, n in enumerate(counts):
            h = self.heard[i]
            if n != self.counts[i] or h is None:
                if n != self.counts[i] and h is not None:
                    self.owed[i] = 0  # heard since the stall: its backlog is in
                self.counts[i] = n
                self.heard[i] = h = now
            out.append(now - h)
        return out

    def stream_alive(self, timeout_ns: int) -> bool:
        """Some vehicle was heard within ``timeout_ns`` of the last tick (else the whole stream stopped, which
        is no single vehicle's fault: the stream rule judges it)."""
        now = self.now
        return now is not None and any(h is not None and now - h <= timeout_ns for h in self.heard)


class FaultLimits(Protocol):
    """The limits the per-vehicle rules read [ns] (``config.AssemblerConfig`` has them)."""

    @property
    def timeout_ns(self) -> int: ...

    @property
    def jump_ns(self) -> int: ...

    @property
    def gap_ns(self) -> int: ...


class LimitsCell(Protocol):
    """Where the limits are read, at every use (``config.ConfigCell``): a change reaches the rules at once."""

    @property
    def config(self) -> FaultLimits: ...


@dataclass(frozen=True)
class Limits:
    """Fixed limits [ns], for a ``PassFaults`` used alone."""

    timeout_ns: int
    jump_ns: int
    gap_ns: int


@dataclass(frozen=True)
class _Fixed:
    config: Limits


class PassFaults:
    """Per-vehicle silence and unfinished-pass reasons of one assembler (stamps in ns; see the module).

    The limits are read from ``cell.config`` at every use (the assembler's ``ConfigCell``, so that a change of
    ``timeout`` at run time reaches these rules); alone, ``timeout_ns``, ``jump_ns`` and ``gap_ns`` fix them.
    """

    def __init__(self, timeout_ns: int = 0, jump_ns: int = 0, gap_ns: int = 0, wall: WallClock | None = None,
                 *, cell: LimitsCell | None = None):
        self.cell: LimitsCell = _Fixed(Limits(timeout_ns, jump_ns, gap_ns)) if cell is None else cell
        self.wall = wall

    @property
    def timeout_ns(self) -> int:
        return self.cell.config.timeout_ns

    @property
    def jump_ns(self) -> int:
        return self.cell.config.jump_ns

    @property
    def gap_ns(self) -> int:
        return self.cell.config.gap_ns

    def silent_channels(self, ch: dict[str, Channel], now: int, open_ns: int,
                        open_wall: int) -> list[tuple[str, bool, int, float]]:
        """(kind, missing, last stamp, wall silence [ns]) of the channels silent for ``timeout`` of stream
        time (and of wall time, with a wall clock) in the pass opened at ``open_ns``. A channel whose newest
        stamp is ahead of ``now`` by more than a stamp jump belongs to a stream that ended (the others
        restarted): missing."""
        out = []
        for kind, c in ch.items():
            newest = c.last
            missing = newest is None or newest < open_ns or newest > now + self.jump_ns
            last = open_ns if missing or newest is None else newest
            if now - last <= self.timeout_ns:
                continue
            quiet = 0.0
            if self.wall is not None:
                # a channel whose samples so far were all NaN has a stamp but no wall time: since the pass opened
                quiet = self.wall.now() - (open_wall if missing or c.wall is None else c.wall)
                if quiet <= self.timeout_ns:
                    continue  # behind in stream time, not in wall time: a lagging topic (fast replay)
            out.append((kind, missing, last, quiet))
        return out

    def silence(self, ch: dict[str, Channel], now: int, open_ns: int, open_wall: int) -> str | None:
        """"" when every channel is silent (the caller says why with ``unfinished``), the reason when one
        channel is, None when none is. With a wall clock a channel counts only after ``DELIVERY_HOLD_NS`` of wall
        time too (max with ``timeout``): its samples may still be on their way."""
        silent = self.silent_channels(ch, now, open_ns, open_wall)
        if self.wall is not None:
            hold = delivery_hold_ns(self.timeout_ns)
            silent = [x for x in silent if x[3] > hold]
        if not silent:
            return None
        if len(silent) == len(ch):
            return ""
        kind, missing, last, _ = silent[0]
        if missing:
            return f"{kind} missing (no {kind} message since the pass began at t={s(last)} s)"
        return f"fell silent on {kind} (no {kind} message for {(now - last) / _NS:.3f} s after t={s(last)} s)"

    def node_silence(self, last: int | None, open_ns: int, quiet_ns: int) -> str:
        """Why a vehicle silent for ``quiet_ns`` of the node's clock (``NodeSilence``) has not finished the pass
        opened at ``open_ns``: missing (nothing of this pass came from it; newest stamp ``last``) or silent."""
        quiet = quiet_ns / _NS
        if last is None or last < open_ns:
            return (f"missing from the convoy (no message since the pass began at t={s(open_ns)} s; none for "
                    f"{quiet:.3f} s of the sync node's clock while the others go on)")
        return (f"fell silent (no message for {quiet:.3f} s of the sync node's clock while the others go on; its "
                f"newest stamp t={s(last)} s)")

    def absent(self, open_ns: int, first_ns: int) -> str:
        """Why a vehicle whose first stamp since the pass opened at ``open_ns`` is ``first_ns``, over ``timeout``
        later, cannot complete it."""
        return (f"missing from the convoy (no message since the pass began at t={s(open_ns)} s; its first at "
                f"t={s(first_ns)} s)")

    def gone(self, left: int | None, open_ns: int, next_ns: int) -> str:
        """Why a vehicle already in its next crossing (its route restarted at ``next_ns``) cannot finish the pass
        opened at ``open_ns``: nothing of the pass came from it (missing), or its rows stop at ``left``."""
        if left is None or left < open_ns:
            return (f"missing from the convoy (no message since the pass began at t={s(open_ns)} s; its next "
                    f"crossing began at t={s(next_ns)} s)")
        return f"fell silent (its samples stop at t={s(left)} s and resume in its next crossing at t={s(next_ns)} s)"

    def unfinished(self, ch: dict[str, Channel], last: int | None, row_ns: int | None, now: int | None,
                   open_ns: int) -> str:
        """Why a vehicle (newest message ``last``, newest row ``row_ns``) has not finished the pass opened
        at ``open_ns``: missing, silent (for how long, never negative: against ``now``, the newest stamp of
        the stream), or behind (it receives, but a lagging channel holds its rows back)."""
        if last is None or last < open_ns or now is None or last > now + self.jump_ns:
            return f"missing from the convoy (no message since the pass began at t={s(open_ns)} s)"
        if now - last > self.gap_ns:
            return f"fell silent (no message for {(now - last) / _NS:.3f} s after t={s(last)} s)"
        kind = min(ch, key=lambda k: _newest(ch[k]))
        return (f"behind the convoy: its rows reach t={s(row_ns)} s, its newest message t={s(last)} s "
                f"(its {kind} topic lags)")
