"""PassAssembler: a stream of per-vehicle sensor samples -> complete convoy crossings.

The sync node's pure-Python core (no rclpy); the offline ``assess BAG`` path uses the same class,
so live and offline results see exactly the same samples.

Samples arrive per vehicle and channel (``imu``, ``laser``, ``odom``) with integer-ns stamps. The
three channels of one vehicle are joined by stamp into rows. Vehicle ``i``'s window runs from the
last row with tire-count distance < ``bridge_start - margin`` to its first row with distance >
``bridge_start + bridge_length + margin`` (both included), widened by ``extension`` seconds of
rows before it, and after it only when the estimator will fit that vehicle's positions over
samples beyond its crop (``estimation.needs_exit_extension``: counts that need the set-membership
fit, i.e. a varying speed; decided from the samples up to the crop end, as the estimator decides).
A pass opens when the first vehicle enters its window and completes when every vehicle has left
its window; it is then emitted as a ``PassData`` (stamps via ``ns_to_seconds``). The estimator
crops [bridge_start - 1 m, bridge_end + 1 m] plus one sample on each side and fits positions over
that plus ``FIT_EXTENSION_S`` before it (and after it, when needed), so margin >= the estimator's
``integration_margin_m`` and extension >= FIT_EXTENSION_S give it exactly the samples it would take
from the full record (live and offline MACs agree). Both set the latency: the pass is complete
``margin / speed`` after the last vehicle leaves the bridge (plus ``extension`` when it is needed).

Faults (counted per vehicle always; they drop the open pass when they hit a vehicle that takes
part in it): lost samples (a gap in stamps > 1.5 x the nominal period learnt from the stream),
late samples (a stamp that falls in an earlier gap), duplicate stamps, stamps going backwards, NaN
values, odometry jumps (a step > ``max_odom_step`` or backwards inside the window), a vehicle
falling silent (no message for ``timeout`` s of stream time while the others go on; with a
``wall_clock`` [ns], as the sync node gives, also for ``timeout`` s of wall time, so that a topic
lagging the others in a fast replay is not taken for a silent vehicle), a vehicle
missing from the convoy (no message since the pass opened), messages on an unexpected frame_id. A
dropped pass is reported at once with a reason naming the vehicle and the fault; the convoy's
remaining samples of that crossing are skipped and the next crossing is assembled normally. A new
crossing starts when a vehicle's odometry falls back below ``bridge_start - margin`` (the
simulator restarts the route for every pass).
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from bridge_monitor import messages
from bridge_monitor.errors import InputError
from bridge_monitor.estimation.pipeline import EstimatorConfig, needs_exit_extension
from bridge_monitor.estimation.synchronisation import FIT_EXTENSION_S
from bridge_monitor.pass_data import PassData, VehicleRecord, ns_to_seconds

CHANNELS = ("imu", "laser", "odom")
_BIT = {"imu": 1, "laser": 2, "odom": 4}
_ALL = 7
_APPROACH, _ON, _DONE, _SKIP, _TAIL = 0, 1, 2, 3, 4
_NS = 1_000_000_000
_TOPIC_RE = re.compile(r"(?:^|/)vehicle_(\d+)/(imu|laser|odom)$")


@dataclass
class VehicleStats:
    """Cumulative counters of one vehicle (all channels), as reported on /diagnostics."""

    received: int = 0
    lost: int = 0
    late: int = 0
    duplicate: int = 0
    backwards: int = 0
    nan: int = 0
    odom_jumps: int = 0
    bad_frame: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class PassOutcome:
    """One crossing: ``pass_data`` when complete and clean, else ``None`` with ``reason``."""

    sequence: int
    pass_data: PassData | None
    reason: str = ""
    vehicle: int | None = None  # the vehicle named in ``reason``
    faults: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.pass_data is not None


class _Channel:
    __slots__ = ("gaps", "last", "period")

    def __init__(self):
        self.last = None  # newest stamp [ns]
        self.period = None  # nominal period learnt from the stream [ns]
        self.gaps: list[tuple[int, int]] = []  # recent (lo, hi) gaps, exclusive


class _Vehicle:
    __slots__ = ("ch", "end_ns", "frames", "index", "last_ns", "last_wall", "pre", "prev_dist", "rows", "state",
                 "stats", "win")

    def __init__(self, index: int):
        self.index = index
        self.ch = {c: _Channel() for c in CHANNELS}
        self.rows: dict[int, list] = {}  # stamp -> [sf, range, dist, speed, mask]
        self.state = _APPROACH
        self.prev_dist = None
        self.pre: deque = deque()  # (stamp, row) before the window, for the extension
        self.end_ns = 0  # stamp [ns] of the first row beyond the window's distance
        self.last_ns = None  # newest stamp on any channel
        self.last_wall = None  # wall_clock() when it arrived
        self.stats = VehicleStats()
        self.win: list[list] = [[], [], [], [], []]  # stamps, sf, range, dist, speed
        self.frames = {
            "imu": messages.imu_frame(index),
            "laser": messages.laser_frame(index),
            "odom": messages.ROUTE_FRAME,
            "child": messages.base_frame(index),
        }


class PassAssembler:
    """Assemble convoy crossings from per-vehicle samples (see the module docstring)."""

    def __init__(
        self,
        vehicle_count: int,
        bridge_start: float,
        bridge_length: float,
        margin: float = EstimatorConfig.integration_margin_m,
        timeout: float = 1.0,
        max_odom_step: float = 0.5,
        extension: float = FIT_EXTENSION_S,
        estimator_config: EstimatorConfig | None = None,
        wall_clock: Callable[[], int] | None = None,
    ):
        if not isinstance(vehicle_count, (int, np.integer)) or vehicle_count < 1:
            raise InputError(f"vehicle_count must be an integer >= 1, got {vehicle_count!r}")
        if not bridge_length > 0:
            raise InputError(f"bridge_length must be > 0 m, got {bridge_length!r}")
        self.estimator_config = estimator_config or EstimatorConfig()
        crop = self.estimator_config.integration_margin_m
        if not margin >= crop:
            raise InputError(f"margin must be >= {crop:g} m (the estimator crops {crop:g} m beyond the bridge), "
                             f"got {margin!r}")
        if not timeout > 0:
            raise InputError(f"timeout must be > 0 s, got {timeout!r}")
        if not max_odom_step > 0:
            raise InputError(f"max_odom_step must be > 0 m, got {max_odom_step!r}")
        self.vehicle_count = int(vehicle_count)
        self.bridge_start = float(bridge_start)
        self.bridge_length = float(bridge_length)
        self.margin = float(margin)
        self.timeout_ns = round(timeout * _NS)
        self.max_odom_step = float(max_odom_step)
        if not extension >= 0:
            raise InputError(f"extension must be >= 0 s, got {extension!r}")
        self.extension = float(extension)
        # In integer ns, like the estimator's fit_slice: a row exactly ``extension`` away is in on every path.
        self._ext_ns = round(self.extension * _NS)
        self._keep_ns = self._ext_ns + _NS  # pre-window rows kept
        self._lo = self.bridge_start - self.margin
        self._hi = self.bridge_start + self.bridge_length + self.margin
        self.vehicles = [_Vehicle(i) for i in range(1, self.vehicle_count + 1)]
        self.outcomes: list[PassOutcome] = []  # appended as crossings end; see pop_outcomes()
        self.sequence = 0  # crossings opened so far
        self.passes_ok = 0
        self.passes_dropped = 0
        self._open = False
        self._open_ns = 0
        self._wall = wall_clock
        self._open_wall = 0
        self._now = None  # newest stamp from any vehicle
        self._checked = None

    # --- input ------------------------------------------------------------------------------
    def add_imu(self, vehicle: int, stamp_ns: int, frame_id: str, specific_force: float) -> None:
        self._add(vehicle, "imu", stamp_ns, frame_id, 0, specific_force, None)

    def add_range(self, vehicle: int, stamp_ns: int, frame_id: str, range_m: float) -> None:
        self._add(vehicle, "laser", stamp_ns, frame_id, 1, range_m, None)

    def add_odom(
        self, vehicle: int, stamp_ns: int, frame_id: str, child_frame_id: str, distance: float, speed: float
    ) -> None:
        v = self._vehicle(vehicle)
        if child_frame_id != v.frames["child"]:
            v.stats.received += 1
            self._bad_frame(v, "odom", f"child_frame_id {child_frame_id!r}", v.frames["child"])
            return
        self._add(vehicle, "odom", stamp_ns, frame_id, 2, distance, speed)

    def add_message(self, vehicle: int, kind: str, data) -> None:
        """Decode one CDR message of ``kind`` (imu | laser | odom) and add it."""
        if kind == "imu":
            self.add_imu(vehicle, *messages.decode_imu(data))
        elif kind == "laser":
            self.add_range(vehicle, *messages.decode_range(data))
        elif kind == "odom":
            self.add_odom(vehicle, *messages.decode_odom(data))
        else:
            raise InputError(f"unknown sensor kind {kind!r}")

    def feed(self, stream) -> list[PassOutcome]:
        """Add (stamp_ns, topic, msgtype, data) tuples (``messages.sensor_stream`` or a bag);
        other topics (``/clock``) are ignored. Returns the outcomes produced (also popped)."""
        for _, topic, _, data in stream:
            m = _TOPIC_RE.search(topic)
            if m is None:
                continue
            i = int(m.group(1))
            if 1 <= i <= self.vehicle_count:
                self.add_message(i, m.group(2), data)
        return self.pop_outcomes()

    def pop_outcomes(self) -> list[PassOutcome]:
        out, self.outcomes = self.outcomes, []
        return out

    def expire(self) -> None:
        """The stream stopped (no message for ``timeout`` s of wall time): drop an open pass,
        naming the first vehicle that has not finished."""
        if self._open:
            for v in self.vehicles:
                if v.state != _DONE:
                    self._fault(v, f"fell silent: the stream stopped after t={_s(v.last_ns)} s")
                    return

    @property
    def pass_open(self) -> bool:
        return self._open

    def stats(self) -> list[VehicleStats]:
        return [v.stats for v in self.vehicles]

    # --- internals ----------------------------------------------------------------------------
    def _vehicle(self, i: int) -> _Vehicle:
        if not 1 <= i <= self.vehicle_count:
            raise InputError(f"vehicle {i} is outside 1..{self.vehicle_count}")
        return self.vehicles[i - 1]

    def _in_pass(self, v: _Vehicle) -> bool:
        return v.state == _ON or v.state == _TAIL or (self._open and v.state == _APPROACH)

    def _add(self, vehicle, kind, t, frame_id, slot, value, speed) -> None:
        v = self._vehicle(vehicle)
        st = v.stats
        st.received += 1
        if frame_id != v.frames[kind]:
            self._bad_frame(v, kind, f"frame_id {frame_id!r}", v.frames[kind])
            return
        ch = v.ch[kind]
        last = ch.last
        if last is not None and t <= last:
            if t == last:
                st.duplicate += 1
                self._event(v, f"duplicate stamp t={_s(t)} s on {kind}")
            elif any(lo < t < hi for lo, hi in ch.gaps):
                st.late += 1
                self._event(v, f"late sample t={_s(t)} s on {kind} (newest {_s(last)} s)")
            else:
                st.backwards += 1
                self._event(v, f"stamp went backwards on {kind}: t={_s(t)} s after {_s(last)} s")
            return
        if value != value or (speed is not None and speed != speed):
            st.nan += 1
            self._event(v, f"NaN {('specific_force', 'laser range', 'odometry')[slot]} at t={_s(t)} s")
            ch.last = t
            return
        if last is not None:
            d = t - last
            p = ch.period
            if p is None or d < p:
                ch.period = p = d if p is None or d > p // 2 else p
            if d > p + (p >> 1):
                if v.state in (_DONE, _SKIP) or (d > self.timeout_ns and not self._in_pass(v)):
                    pass  # a pause between crossings: nothing lost
                else:
                    n = max(1, round(d / p) - 1)
                    st.lost += n
                    ch.gaps.append((last, t))
                    del ch.gaps[:-16]
                    self._event(v, f"{n} {kind} sample(s) lost between t={_s(last)} s and {_s(t)} s")
        ch.last = t
        if v.last_ns is None or t > v.last_ns:
            v.last_ns = t
            if self._wall is not None:
                v.last_wall = self._wall()
        row = v.rows.get(t)
        if row is None:
            row = v.rows[t] = [0.0, 0.0, 0.0, 0.0, 0]
        row[slot] = value
        if speed is not None:
            row[3] = speed
        row[4] |= _BIT[kind]
        if row[4] == _ALL:
            del v.rows[t]
            if len(v.rows) > 64:  # rows older than a complete one miss a lost channel
                for k in [k for k in v.rows if k < t]:
                    del v.rows[k]
            self._row(v, t, row)
        if self._now is None or t > self._now:
            self._now = t
            if self._open and (self._checked is None or t - self._checked >= 10_000_000):
                self._checked = t
                self._check_silence(t)

    def _row(self, v: _Vehicle, t: int, row: list) -> None:
        dist = row[2]
        prev = v.prev_dist
        v.prev_dist = dist
        if (prev is None or dist < prev) and dist < self._lo and v.state in (_DONE, _SKIP, _APPROACH):
            if self._open and v.state == _DONE:  # a new crossing starts before the last one ended
                u = next(u for u in self.vehicles if u.state != _DONE)
                self._fault(u, self._silence(u, t))
            v.state = _APPROACH  # the route restarted: a new crossing
            v.pre.clear()
            v.pre.append((t, row))
            return
        jump = None
        if prev is not None:
            step = dist - prev
            if step > self.max_odom_step or step < 0:
                v.stats.odom_jumps += 1
                jump = f"odometry jump {step:+.3f} m ({prev:.3f} -> {dist:.3f} m) at t={_s(t)} s"
        if v.state == _APPROACH:
            if dist < self._lo:
                pre = v.pre
                pre.append((t, row))
                while pre[0][0] < t - self._keep_ns:
                    pre.popleft()
            else:
                v.state = _ON
                for w in v.win:
                    w.clear()
                if not self._open:
                    self._open_pass(t)
                if v.pre:  # the sample before the window and ``extension`` s before it
                    first = v.pre[-1][0] - self._ext_ns
                    for tp, rp in v.pre:
                        if tp >= first:
                            self._append(v.win, tp, rp)
                v.pre.clear()
        if jump is not None:
            self._event(v, jump)
        if v.state == _TAIL and t - v.end_ns > self._ext_ns:
            self._done(v)
        elif v.state == _ON or v.state == _TAIL:
            self._append(v.win, t, row)
            if v.state == _ON and dist > self._hi:
                v.state = _TAIL
                v.end_ns = t
                if self.extension == 0 or not self._needs_tail(v):
                    self._done(v)
        elif v.state == _SKIP and dist > self._hi:
            v.state = _DONE

    def _needs_tail(self, v: _Vehicle) -> bool:
        lead = self.vehicles[0]
        if not lead.win[0]:
            return True  # vehicle 1 has no window: the pass fails anyway
        try:
            return needs_exit_extension(self.estimator_config, self.bridge_start, self.bridge_length,
                                        lead.win[0], lead.win[3], v.win[0], v.win[3])
        except ValueError:  # e.g. too few samples for the spline: the estimator refuses the pass
            return True

    def _done(self, v: _Vehicle) -> None:
        v.state = _DONE
        if self._open and all(u.state == _DONE for u in self.vehicles):
            self._complete()

    @staticmethod
    def _append(w: list, t: int, row: list) -> None:
        w[0].append(t)
        w[1].append(row[0])
        w[2].append(row[1])
        w[3].append(row[2])
        w[4].append(row[3])

    def _open_pass(self, t: int) -> None:
        for u in self.vehicles:  # a vehicle that has not restarted its route must still cross
            if u.state in (_DONE, _SKIP):
                u.state = _APPROACH
                u.pre.clear()
        self.sequence += 1
        self._open = True
        self._open_ns = t
        if self._wall is not None:
            self._open_wall = self._wall()
        self._checked = t

    def _silence(self, v: _Vehicle, now: int) -> str:
        if v.last_ns is None or v.last_ns < self._open_ns:
            return f"missing from the convoy (no message since the pass began at t={_s(self._open_ns)} s)"
        return f"fell silent (no message for {(now - v.last_ns) / _NS:.3f} s after t={_s(v.last_ns)} s)"

    def _check_silence(self, now: int) -> None:
        for v in self.vehicles:
            if v.state == _DONE:
                continue
            missing = v.last_ns is None or v.last_ns < self._open_ns
            last = self._open_ns if missing else v.last_ns
            if now - last > self.timeout_ns:
                if self._wall is not None and self._wall() - (self._open_wall if missing else v.last_wall) \
                        <= self.timeout_ns:
                    continue  # behind in stream time, not in wall time: a lagging topic (fast replay)
                self._fault(v, self._silence(v, now))
                return

    def _bad_frame(self, v: _Vehicle, kind: str, got: str, expected: str) -> None:
        v.stats.bad_frame += 1
        self._event(v, f"unexpected {got} on {kind} (expected {expected!r})")

    def _event(self, v: _Vehicle, text: str) -> None:
        if self._in_pass(v):
            self._fault(v, text)

    def _fault(self, v: _Vehicle, text: str) -> None:
        if not self._open:
            return
        reason = f"vehicle_{v.index}: {text}"
        self.outcomes.append(PassOutcome(self.sequence, None, reason, v.index, [reason]))
        self.passes_dropped += 1
        self._open = False
        for u in self.vehicles:  # skip the rest of this crossing
            if u.state != _DONE:
                u.state = _SKIP
            for w in u.win:
                w.clear()

    def _complete(self) -> None:
        recs = []
        for v in self.vehicles:
            w = v.win
            recs.append(
                VehicleRecord(
                    stamps=ns_to_seconds(np.array(w[0], dtype=np.int64)),
                    specific_force=np.array(w[1], dtype=np.float64),
                    laser_range=np.array(w[2], dtype=np.float64),
                    distance=np.array(w[3], dtype=np.float64),
                    speed=np.array(w[4], dtype=np.float64),
                )
            )
            for x in w:
                x.clear()
        pd = PassData(tuple(recs), self.bridge_start, self.bridge_length, self.sequence)
        self.outcomes.append(PassOutcome(self.sequence, pd))
        self.passes_ok += 1
        self._open = False


def _s(ns) -> str:
    return "?" if ns is None else f"{ns / _NS:.3f}"


def shift_stamps(pass_data: PassData, offset_ns: int, sequence: int | None = None) -> PassData:
    """The same pass with every stamp moved by ``offset_ns`` (exact in integer ns), so that
    consecutive passes published by the simulator node keep stamps and /clock increasing."""
    recs = []
    for r in pass_data.vehicles:
        ns = messages.seconds_to_ns(r.stamps) + int(offset_ns)
        recs.append(VehicleRecord(ns_to_seconds(ns), r.specific_force, r.laser_range, r.distance, r.speed))
    seq = pass_data.sequence if sequence is None else sequence
    return PassData(tuple(recs), pass_data.bridge_start, pass_data.bridge_length, seq)


def crossing_bounds_ns(pass_data: PassData) -> tuple[int, int]:
    """(first, last) stamp [ns] of a pass over all vehicles."""
    firsts = [int(messages.seconds_to_ns(r.stamps[:1])[0]) for r in pass_data.vehicles if len(r)]
    lasts = [int(messages.seconds_to_ns(r.stamps[-1:])[0]) for r in pass_data.vehicles if len(r)]
    if not firsts:
        raise InputError("the pass has no samples")
    return min(firsts), max(lasts)
