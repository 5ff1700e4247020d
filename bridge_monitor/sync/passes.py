"""PassAssembler: a stream of per-vehicle sensor samples -> complete convoy crossings.

The sync node's pure-Python core (no rclpy); the offline ``assess BAG`` path uses the same class,
so live and offline results see exactly the same samples. ``PassAssembler`` is a thin facade over
three parts, each in its own module, all reading one ``AssemblerConfig`` (``config.py``) from one
``ConfigCell``, so that a change at run time (``reconfigure``, the sync node's ``timeout``) reaches
every rule that uses it:

- ``channels.py`` (``Channels``) cleans each channel: frame ids, the rate bound, the stamp screen,
  order, NaN and gaps (``faults.Channel``), and resamples the laser and odometry at the IMU stamps.
- ``window.py`` (``Windowing``) moves each vehicle through its window around the bridge, row by row.
- ``crossing.py`` (``Crossing``) runs a pass from open to close: which crossing a vehicle is in,
  silence and timeouts, why a pass is unfinished, and the ``PassData`` it emits.

Samples arrive per vehicle and channel (``imu``, ``laser``, ``odom``) with integer-ns stamps. Each
channel's stamps are screened first: a stamp more than ``stamp_jump`` from the channel's newest is
held; four in order are a new stream time (backwards: a restart, which drops the open pass and is
reported in ``notices``; a lagging channel restarting into the run the others already began joins it; forwards:
a pause), a single one is refused (``future`` / ``foreign``). The
laser and the odometry are then resampled at the vehicle's IMU stamps (``resampling.Aligner``: cubic
for the range, linear for the counts, exact where the stamps coincide, refused across gaps beyond
``max_gap``), giving one row per IMU sample. Vehicle ``i``'s window runs from the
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

Faults (detected by ``faults.py``, apart from the windowing; counted per vehicle always; they drop the
open pass when they hit a vehicle that takes part in it): lost samples (a gap in stamps > 1.5 x the
nominal period learnt from each channel), late samples (a stamp that falls in an earlier gap), duplicate
stamps, stamps going backwards, NaN values, odometry jumps (a step > ``max_odom_step`` or backwards
inside the window), a vehicle falling silent (no message for ``timeout`` s of stream time while the
others go on; with a ``wall_clock`` [ns], as the sync node gives, also for max(``timeout``, 5 s) of wall
time, so that a topic lagging the others in a fast replay, or samples held up by a reliable link's repair,
are not taken for a silent vehicle: ``faults.DELIVERY_HOLD_NS``), a vehicle missing from the convoy (no
message since the pass opened), one channel silent while the others go on (the same), messages on an
unexpected frame_id, infinite values
(except a laser's +-inf, REP-117's no return, which is carried to the estimator as a missing sample),
stamp jumps and resampling gaps. Passes whose stamps reach 2**53 ns (epoch time) carry them relative to
``PassData.stamp_origin_ns``, so their float seconds stay exact. A dropped pass is reported at once with
a reason naming the vehicle and the fault; the convoy's remaining samples of that crossing are skipped
and the next crossing is assembled normally. A new crossing starts when a vehicle's odometry falls back
below ``bridge_start - margin`` (the simulator restarts the route for every pass). A pass holds one
crossing of every vehicle: for each, the one it is in after the restart of the vehicle that opened the
pass (in the stream's first crossing, its first), until that vehicle restarts again (``_crossing_of``).
A vehicle reaching its window in an earlier crossing, or in one whose pass was dropped, skips it; a
stream that begins past a vehicle's window start (a node started mid-crossing) makes the pass of that
crossing refused at once.

A vehicle's state (``State``) is decided on its rows, which lag its newest messages by its slowest
channel: stamp gaps and faulty samples are therefore judged when the rows reach them, and live (with a wall clock) the
rows of a vehicle that begins the next crossing while the last one still waits for a lagging vehicle
are held (at most ``buffer`` s of stream time) and taken when the last one ends. Bounds, set by the
sync node (None offline, where the bag bounds the input): ``max_rate`` samples per channel in one
second of stream time (the rest of it is dropped and counted as ``flood``) and ``max_window`` s of
stream time per window. Every pass carries the assembler's ``run_id``.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Iterable
from typing import Any, Protocol

from bridge_monitor.errors import InputError
from bridge_monitor.msgs import sensors as messages
from bridge_monitor.pass_data import PassData, VehicleRecord, ns_to_seconds
from bridge_monitor.sync.config import FRAMES, AssemblerConfig, ConfigCell
from bridge_monitor.sync.crossing import Crossing, PassOutcome
from bridge_monitor.sync.faults import NodeSilence, PassFaults, VehicleStats, WallClock, delivery_hold_ns
from bridge_monitor.sync.vehicle import State, Vehicle

__all__ = ["FRAMES", "AssemblerConfig", "PassAssembler", "PassOutcome", "State", "VehicleStats",
           "crossing_bounds_ns", "shift_stamps"]

_NS = 1_000_000_000
_EXACT_NS = 2**53  # integer ns exact in float64 below this
_TOPIC_RE = re.compile(r"(?:^|/)vehicle_(\d+)/(imu|laser|odom)$")


class SampleSink(Protocol):
    """What takes decoded samples: a PassAssembler, or a RouteAssembler's parts together."""

    def add_imu(self, *args: Any, **kwargs: Any) -> None: ...

    def add_range(self, *args: Any, **kwargs: Any) -> None: ...

    def add_odom(self, *args: Any, **kwargs: Any) -> None: ...


def add_message(sink: SampleSink, vehicle: int, kind: str, data: bytes | memoryview) -> None:
    """Decode one CDR message of ``kind`` (imu | laser | odom) and add it to ``sink``."""
    if kind == "imu":
        sink.add_imu(vehicle, *messages.decode_imu(data))
    elif kind == "laser":
        sink.add_range(vehicle, *messages.decode_range(data))
    elif kind == "odom":
        sink.add_odom(vehicle, *messages.decode_odom(data))
    else:
        raise InputError(f"unknown sensor kind {kind!r}")


def sensor_messages(stream: Iterable[tuple[int, str, str, bytes]], vehicle_count: int):
    """(vehicle, kind, data) of the convoy's sensor messages in a (stamp_ns, topic, msgtype, data) stream;
    other topics (``/clock``) and vehicles beyond ``vehicle_count`` are skipped."""
    for _, topic, _, data in stream:
        m = _TOPIC_RE.search(topic)
        if m is not None and 1 <= int(m.group(1)) <= vehicle_count:
            yield int(m.group(1)), m.group(2), data


class PassAssembler:
    """Assemble convoy crossings from per-vehicle samples (see the module docstring).

    ``PassAssembler(config)`` with an ``AssemblerConfig``, or ``PassAssembler(vehicle_count, bridge_start,
    bridge_length, **fields)`` with its fields (as before the config existed); ``wall_clock`` [ns] is the sync
    node's steady clock (None offline).
    """

    def __init__(self, *args: Any, wall_clock: Callable[[], int] | None = None, **fields: Any):
        if len(args) == 1 and isinstance(args[0], AssemblerConfig) and not fields:
            config = args[0]
        else:
            config = AssemblerConfig(*args, **fields)
        self.cell = ConfigCell(config)
        self.outcomes: list[PassOutcome] = []  # appended as crossings end; see pop_outcomes()
        self.notices: list[str] = []  # stream events worth a warning (restarts); see pop_notices()
        self.crossing = Crossing(self.cell, None if wall_clock is None else WallClock(wall_clock), self.outcomes,
                                 self.notices)
        self._add = self.crossing.channels.add
        self.silence = NodeSilence(config.vehicle_count)  # judged at the node's ticks (``tick``)

    # --- configuration ----------------------------------------------------------------------
    @property
    def config(self) -> AssemblerConfig:
        """The configuration every part reads (``reconfigure`` replaces it)."""
        return self.cell.config

    def reconfigure(self, **changes: Any) -> AssemblerConfig:
        """Change settings at run time (``AssemblerConfig.changed``: validated, one-line errors naming the key;
        the fields in ``config.FIXED`` cannot change). Every part reads the new config from then on."""
        self.cell.config = self.cell.config.changed(**changes)
        return self.cell.config

    @property
    def timeout_ns(self) -> int:
        """Silence limit [ns] (the config's); setting it reconfigures ``timeout``."""
        return self.cell.config.timeout_ns

    @timeout_ns.setter
    def timeout_ns(self, value: int) -> None:
        self.reconfigure(timeout=int(value) / _NS)

    vehicle_count = property(lambda self: self.cell.config.vehicle_count)
    bridge_start = property(lambda self: self.cell.config.bridge_start)
    bridge_length = property(lambda self: self.cell.config.bridge_length)
    margin = property(lambda self: self.cell.config.margin)
    extension = property(lambda self: self.cell.config.extension)
    bridge_id = property(lambda self: self.cell.config.bridge_id)
    run_id = property(lambda self: self.cell.config.run_id)
    estimator_config = property(lambda self: self.cell.config.estimator_config)

    # --- input ------------------------------------------------------------------------------
    def add_imu(self, vehicle: int, stamp_ns: int, frame_id: str, specific_force: float) -> None:
        self._add(vehicle, "imu", stamp_ns, frame_id, specific_force, None)

    def add_range(self, vehicle: int, stamp_ns: int, frame_id: str, range_m: float) -> None:
        self._add(vehicle, "laser", stamp_ns, frame_id, range_m, None)

    def add_odom(self, vehicle: int, stamp_ns: int, frame_id: str, child_frame_id: str, distance: float,
                 speed: float) -> None:
        self.crossing.channels.add_odom(vehicle, stamp_ns, frame_id, child_frame_id, distance, speed)

    def add_message(self, vehicle: int, kind: str, data: bytes | memoryview) -> None:
        """Decode one CDR message of ``kind`` (imu | laser | odom) and add it."""
        add_message(self, vehicle, kind, data)

    def feed(self, stream: Iterable[tuple[int, str, str, bytes]]) -> list[PassOutcome]:
        """Add (stamp_ns, topic, msgtype, data) tuples (``messages.sensor_stream`` or a bag);
        other topics (``/clock``) are ignored. Returns the outcomes produced (also popped)."""
        for i, kind, data in sensor_messages(stream, self.vehicle_count):
            self.add_message(i, kind, data)
        return self.pop_outcomes()

    def pop_outcomes(self) -> list[PassOutcome]:
        out = list(self.outcomes)
        self.outcomes.clear()  # the list is shared with the crossing
        return out

    def pop_notices(self) -> list[str]:
        out = list(self.notices)
        self.notices.clear()
        return out

    def expire(self) -> None:
        """The stream stopped (no message for ``timeout`` s of wall time): drop an open pass,
        naming the first vehicle that has not finished."""
        self.crossing.expire()

    def tick(self, now_ns: int) -> list[tuple[int, int]]:
        """The node's periodic look at its clock, ``now_ns`` [ns] (``faults.NodeSilence`` says which clock):
        (vehicle, silence [ns]) of every vehicle that sent nothing for more than ``timeout`` of it while another
        vehicle was heard and has sent stamps beyond its newest by over ``timeout`` / 2, without waiting for its
        sample or for ``timeout`` of the others' stream time; the open pass such a vehicle has not finished is
        dropped naming it (an outcome) once its silence also exceeds ``faults.DELIVERY_HOLD_NS`` (its samples may
        be on their way; a gap in them when they come drops it at once). When no vehicle was heard within
        ``timeout``, the stream stopped (a
        paused replay, a convoy parked): no vehicle is named (``expire``, the node's watchdog, ends the pass)."""
        silences = self.silence.tick(now_ns, [v.stats.received for v in self.crossing.vehicles])
        timeout = self.cell.config.timeout_ns
        if not self.silence.stream_alive(timeout):
            return []
        lead = timeout // 2
        stamps = [v.last_ns for v in self.crossing.vehicles]

        def behind(i: int) -> bool:  # another vehicle sent stamps beyond this one's newest by over timeout / 2
            mine = stamps[i - 1]
            return any(t is not None and (mine is None or t - mine > lead) for k, t in enumerate(stamps, 1) if k != i)

        # A vehicle the others' stamps have not left behind by timeout / 2 is not named on the clock alone: at the
        # end of a bag, or while a loaded node (load average 20-30 measured) takes its topics in bursts, it was
        # found silent on the clock for a second while its samples were only queued behind the others'.
        grace = self.silence.grace
        silent = [(i, q) for i, q in enumerate(silences, start=1) if q > timeout + grace(i - 1) and behind(i)]
        # Reported from ``timeout`` on; the pass is dropped on the clock alone only after the delivery hold, since
        # a vehicle's samples can be seconds late over a reliable link (faults.DELIVERY_HOLD_NS). Its samples
        # coming with a gap drop it at once, whole they let it complete.
        hold = delivery_hold_ns(timeout)
        due = [(i, q) for i, q in silent if q > hold + grace(i - 1)]
        if due:
            self.crossing.node_silent(due)
        return silent

    def restart_silence(self, stall_ns: int = 0) -> None:
        """The node stalled (for ``stall_ns`` [ns]): silences on its clock count again from its next tick, and a
        vehicle not heard since has ``stall_ns`` more while its queued samples come in (``NodeSilence``)."""
        self.silence.restart(stall_ns)

    # --- state --------------------------------------------------------------------------------
    @property
    def pass_open(self) -> bool:
        return self.crossing.is_open

    @property
    def passes_ok(self) -> int:
        return self.crossing.passes_ok

    @property
    def passes_dropped(self) -> int:
        return self.crossing.passes_dropped

    @property
    def sequence(self) -> int:
        """Crossings opened so far."""
        return self.crossing.sequence

    @property
    def vehicles(self) -> list[Vehicle]:
        return self.crossing.vehicles

    @property
    def faults(self) -> PassFaults:
        return self.crossing.faults

    def stats(self) -> list[VehicleStats]:
        return [v.stats for v in self.crossing.vehicles]


def shift_stamps(pass_data: PassData, offset_ns: int, sequence: int | None = None) -> PassData:
    """The same pass with every stamp moved by ``offset_ns`` (exact in integer ns), so that
    consecutive passes published by the simulator node keep stamps and /clock increasing. When the
    shifted stamps reach 2**53 ns (epoch time), the offset goes into ``stamp_origin_ns`` instead."""
    seq = pass_data.sequence if sequence is None else sequence
    origin = int(pass_data.stamp_origin_ns) + int(offset_ns)
    recs = pass_data.vehicles
    if abs(origin) < _EXACT_NS // 2:
        recs = tuple(VehicleRecord(ns_to_seconds(messages.seconds_to_ns(r.stamps) + origin), r.specific_force,
                                   r.laser_range, r.distance, r.speed) for r in recs)
        origin = 0
    return dataclasses.replace(pass_data, vehicles=tuple(recs), sequence=seq, stamp_origin_ns=origin)


def crossing_bounds_ns(pass_data: PassData) -> tuple[int, int]:
    """(first, last) absolute stamp [ns] of a pass over all vehicles."""
    firsts = [int(messages.seconds_to_ns(r.stamps[:1])[0]) for r in pass_data.vehicles if len(r)]
    lasts = [int(messages.seconds_to_ns(r.stamps[-1:])[0]) for r in pass_data.vehicles if len(r)]
    if not firsts:
        raise InputError("the pass has no samples")
    return min(firsts) + pass_data.stamp_origin_ns, max(lasts) + pass_data.stamp_origin_ns
