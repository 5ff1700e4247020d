"""RouteAssembler: the crossings of every bridge of a route from one sensor stream (core, no rclpy).

One ``PassAssembler`` per bridge, each fed every sample: each cuts its own bridge's window
(``[start - margin, end + margin]`` plus its extension) exactly as a single-bridge assembler does,
so a route's pass of bridge A is bit for bit the pass a sync node configured with A's start and
length alone would give (live = offline holds per bridge). The convoy passing A, then B gives a
pass of A, then one of B, each carrying its ``bridge_id`` and its own sequence number (crossings
of that bridge so far). Cost: every sample is screened and resampled once per bridge.

It has the interface of ``PassAssembler`` the sync node and the bag reader use: ``add_*``,
``add_message``, ``feed``, ``pop_outcomes``, ``pop_notices``, ``expire``, ``tick``, ``pass_open``,
``stats``, ``config`` and ``reconfigure`` (every part). Outcomes come in the order the crossings
end. Stream notices (restarts) are the same in every part and are reported once; each statistics
counter is the largest of the parts' (some counters, such as lost samples between crossings, depend
on where a bridge is).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from bridge_monitor.sync.config import AssemblerConfig
from bridge_monitor.sync.passes import PassAssembler, PassOutcome, VehicleStats, add_message, sensor_messages

if TYPE_CHECKING:
    from bridge_monitor.route import Route


class _EveryPart:
    """A setting of every part: read from the first, set on all."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, obj, owner=None):
        return self if obj is None else getattr(obj.parts[0], self.name)

    def __set__(self, obj, value) -> None:
        for p in obj.parts:
            setattr(p, self.name, value)


class RouteAssembler:
    """Crossings of every bridge of ``route`` (see the module docstring).

    ``config`` (an ``AssemblerConfig``; its geometry and bridge id are each bridge's) or ``options`` (its
    fields, as PassAssembler's) set every part; ``wall_clock`` as PassAssembler's.
    """

    def __init__(self, vehicle_count: int, route: Route, *, config: AssemblerConfig | None = None,
                 wall_clock: Callable[[], int] | None = None, **options: Any):
        if config is None:
            first_bridge = route.bridges[0]
            config = AssemblerConfig(vehicle_count, first_bridge.start, first_bridge.length, **options)
        elif options or config.vehicle_count != vehicle_count:
            raise TypeError("RouteAssembler: give config or options, with config's vehicle_count")
        frames = {**config.frames, "odom": route.frame}  # the route's frame
        self.route = route
        self.parts = [PassAssembler(dataclasses.replace(config, bridge_start=b.start, bridge_length=b.length,
                                                        bridge_id=b.id, frames=frames), wall_clock=wall_clock)
                      for b in route.bridges]
        first = self.parts[0]
        self.vehicle_count = first.vehicle_count
        self.margin = first.margin
        self.run_id = first.run_id
        self.outcomes: list[PassOutcome] = []
        self.notices: list[str] = []

    @property
    def config(self) -> AssemblerConfig:
        """The first bridge's config (the others differ only in geometry and bridge id)."""
        return self.parts[0].config

    def reconfigure(self, **changes: Any) -> AssemblerConfig:
        """``PassAssembler.reconfigure`` of every part."""
        for p in self.parts:
            p.reconfigure(**changes)
        return self.config

    # --- the PassAssembler interface ---------------------------------------------------------
    def add_imu(self, vehicle: int, stamp_ns: int, frame_id: str, specific_force: float) -> None:
        for p in self.parts:
            p.add_imu(vehicle, stamp_ns, frame_id, specific_force)
        self._collect()

    def add_range(self, vehicle: int, stamp_ns: int, frame_id: str, range_m: float) -> None:
        for p in self.parts:
            p.add_range(vehicle, stamp_ns, frame_id, range_m)
        self._collect()

    def add_odom(self, vehicle: int, stamp_ns: int, frame_id: str, child_frame_id: str, distance: float,
                 speed: float) -> None:
        for p in self.parts:
            p.add_odom(vehicle, stamp_ns, frame_id, child_frame_id, distance, speed)
        self._collect()

    def add_message(self, vehicle: int, kind: str, data) -> None:
        """Decode one CDR message of ``kind`` (imu | laser | odom) once and add it to every part."""
        add_message(self, vehicle, kind, data)

    def feed(self, stream) -> list[PassOutcome]:
        """As ``PassAssembler.feed``: (stamp_ns, topic, msgtype, data) tuples in, the outcomes produced out."""
        for i, kind, data in sensor_messages(stream, self.vehicle_count):
            self.add_message(i, kind, data)
        return self.pop_outcomes()

    def pop_outcomes(self) -> list[PassOutcome]:
        out, self.outcomes = self.outcomes, []
        return out

    def pop_notices(self) -> list[str]:
        out, self.notices = self.notices, []
        return out

    def expire(self) -> None:
        for p in self.parts:
            p.expire()
        self._collect()

    def tick(self, now_ns: int) -> list[tuple[int, int]]:
        """As ``PassAssembler.tick``, for every bridge's part (they receive the same messages)."""
        silent = [p.tick(now_ns) for p in self.parts]  # every part drops its own open pass
        self._collect()
        return silent[0]

    def restart_silence(self, stall_ns: int = 0) -> None:
        for p in self.parts:
            p.restart_silence(stall_ns)

    @property
    def pass_open(self) -> bool:
        return any(p.pass_open for p in self.parts)

    @property
    def passes_ok(self) -> int:
        return sum(p.passes_ok for p in self.parts)

    @property
    def passes_dropped(self) -> int:
        return sum(p.passes_dropped for p in self.parts)

    timeout_ns = _EveryPart()  # the sync node changes it at run time (its ``timeout`` parameter)

    def stats(self) -> list[VehicleStats]:
        out = []
        for per_part in zip(*(p.stats() for p in self.parts), strict=True):
            out.append(VehicleStats(**{f.name: max(getattr(s, f.name) for s in per_part)
                                       for f in dataclasses.fields(VehicleStats)}))
        return out

    # --- internals ----------------------------------------------------------------------------
    def _collect(self) -> None:
        first = self.parts[0]
        if first.notices:
            self.notices.extend(first.pop_notices())
        for p in self.parts:
            p.notices.clear()
            if p.outcomes:
                self.outcomes.extend(p.pop_outcomes())
