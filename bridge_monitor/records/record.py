"""The assessment record: one plain, versioned, JSON-able record per pass (core, no rclpy).

An ``Assessment`` says what Steps 1-4 found; the record adds where and when: the bridge, the pass
sequence and the sync node's run it belongs to (``run_id``: a restarted sync node numbers its passes
from 1 again in a new run, so (run_id, sequence) names a pass; empty for passes assembled offline),
the vehicles, the crossing's entry and exit times (integer ns), the baseline's id, the pass's first natural
frequency f1 [Hz] (``Assessment.frequencies_hz[0]``; None when not estimated) and the convoy's mean speed over the
bridge [m/s] (``estimation.conditions.convoy_speed``: each monitoring vehicle's tire-count distance travelled
between its first and last sample on the bridge over that time, averaged over the vehicles; None when no vehicle
has two samples there), and the energy share of the first modal history above 4.5 Hz
(``Assessment.band_share``, what several ``frequency``-method passes are decided by; None when not read).
Records written before f1, speed and the share were recorded lack them (None).
The estimator node publishes it (``record_message``), ``assess --json`` prints its fields for each
pass, and the history store (``bridge_monitor.history``) keeps it. docs/history.md lists the fields.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Literal, overload

import numpy as np

from bridge_monitor.errors import InputError
from bridge_monitor.estimation.conditions import convoy_speed
from bridge_monitor.pass_data import seconds_to_ns

FORMAT = "bridge_monitor.assessment/1"
#: The bridge id of a pass that names none (``PassData.bridge_id`` empty: the route's only bridge).
DEFAULT_BRIDGE_ID = "bridge"


def bridge_name(bridge: str) -> str:
    """``bridge b1``; the default id (a bridge without a route or bridge_id) as ``the bridge (id 'bridge')``."""
    return f"the bridge (id {bridge!r})" if bridge == DEFAULT_BRIDGE_ID else f"bridge {bridge}"
STATES = ("consistent", "deviates", "invalid", "undetermined")  # undetermined: outside the baseline's conditions
#   (with a reason), or a frequency-method pass against too few healthy f1 to be judged alone (no reason)
RUN_ID = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
#: Stamps from this on (2001-09-09) are epoch time; earlier ones are stream time (simulator, bags).
EPOCH_STAMPS_NS = 10**18
#: Longest key_id / signature text accepted in a record (a signature is 64 hex digits).
MAX_SIGNATURE_TEXT = 128


@dataclass(frozen=True)
class Crossing:
    """Where and when one pass happened: the context the Assessment lacks."""

    bridge_id: str
    sequence: int
    vehicle_ids: tuple[str, ...]
    entry_ns: int  # vehicle 1 reaches the bridge start
    exit_ns: int  # the last vehicle reaches the bridge end (the record's stamp)
    run_id: str = ""  # the sync node's run (PassData.run_id)
    speed_mps: float | None = None  # the convoy's mean speed over the bridge (conditions.convoy_speed)


def stamp_text(ns: int) -> str:
    """A stamp for people: a UTC time for epoch stamps, else stream seconds."""
    if ns >= EPOCH_STAMPS_NS:
        return datetime.fromtimestamp(ns // 10**9, tz=timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"t={ns / 1e9:.3f}s"


def vehicle_ids(count: int) -> tuple[str, ...]:
    """Ids of the vehicles front to back: their topic prefixes ``vehicle_<i>``."""
    return tuple(f"vehicle_{i}" for i in range(1, count + 1))


def _stamp_at(vehicle, origin_ns: int, x: float, fallback: int) -> int:
    """Absolute ns of the vehicle's first sample at or beyond route position x (else its first
    (fallback 0) or last (fallback -1) sample; 0 without samples)."""
    if len(vehicle) == 0:
        return 0
    reached = np.asarray(vehicle.distance, dtype=float) >= x
    k = int(np.argmax(reached)) if reached.any() else (fallback % len(vehicle))
    return origin_ns + int(seconds_to_ns(vehicle.stamps[k:k + 1])[0])


def crossing(pass_data, default_bridge_id: str = DEFAULT_BRIDGE_ID) -> Crossing:
    """The Crossing of a PassData: entry = vehicle 1 at the bridge start, exit = the last vehicle at
    the bridge end (tire-count distance; the first or last sample when a vehicle never gets there); the speed
    [m/s] is ``conditions.convoy_speed`` of the pass."""
    vs = pass_data.vehicles
    origin = int(pass_data.stamp_origin_ns)
    entry = _stamp_at(vs[0], origin, pass_data.bridge_start, 0) if vs else 0
    exit_ = _stamp_at(vs[-1], origin, pass_data.bridge_end, -1) if vs else 0
    bridge = pass_data.bridge_id or default_bridge_id
    return Crossing(bridge, int(pass_data.sequence), vehicle_ids(len(vs)), entry, exit_, pass_data.run_id,
                    convoy_speed(pass_data))


@dataclass(frozen=True)
class AssessmentRecord:
    """One pass's assessment in its context. ``baseline`` is the baseline's name (``sine`` or its
    path), ``baseline_id`` the first 16 hex digits of its file's SHA-256 (None for the sines);
    ``mac_mean`` is None and the lists are empty when the pass is invalid (``reason`` says why).
    ``key_id`` and ``signature`` (hex HMAC-SHA256, ``bridge_monitor.records.signing``) are None when unsigned.
    ``f1_hz`` is the pass's first natural frequency [Hz] (None: not estimated, an invalid pass, or a record
    from before f1 was recorded); ``speed_mps`` the convoy's mean speed over the bridge [m/s] (None: not
    measured, or a record from before it was recorded); ``band_share`` the pass's energy share above 4.5 Hz, in
    [0, 1] (None: not read, an invalid pass, or a record from before it was recorded)."""

    bridge_id: str
    sequence: int
    vehicle_ids: tuple[str, ...]
    entry_ns: int
    exit_ns: int
    method: str
    baseline: str
    baseline_id: str | None
    threshold: float
    valid: bool
    reason: str | None
    state: str
    mac_mean: float | None
    mac: tuple[float, ...]
    positions_m: tuple[float, ...]
    mode_shapes: tuple[tuple[float, ...], ...]
    key_id: str | None = None
    signature: str | None = None
    run_id: str = ""  # the sync node's run; "" for a record of an offline pass or of an older node
    f1_hz: float | None = None
    speed_mps: float | None = None
    band_share: float | None = None

    @property
    def stamp_ns(self) -> int:
        """The record's stamp: the crossing's exit time."""
        return self.exit_ns

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["vehicle_ids"] = list(self.vehicle_ids)
        d["mac"], d["positions_m"] = list(self.mac), list(self.positions_m)
        d["mode_shapes"] = [list(s) for s in self.mode_shapes]
        return {"format": FORMAT, "stamp_ns": self.stamp_ns} | d

    @classmethod
    def from_dict(cls, d, what: str = "record") -> AssessmentRecord:
        """A record from its dict form, every field checked (InputError naming the field)."""
        return _parse(d, what)


def build_record(assessment, where: Crossing, baseline=None) -> AssessmentRecord:
    """The record of an Assessment of the pass described by ``where``, against ``baseline``
    (a ``Baseline`` or None for the sines)."""
    a = assessment.to_dict()  # non-finite values already None
    valid = bool(a["valid"])
    f1 = a["frequencies_hz"][0] if valid and a["frequencies_hz"] else None
    share = a.get("band_share") if valid else None
    return AssessmentRecord(
        bridge_id=where.bridge_id, sequence=where.sequence, vehicle_ids=tuple(where.vehicle_ids),
        entry_ns=int(where.entry_ns), exit_ns=int(where.exit_ns), method=a["method"],
        baseline=baseline.source if baseline is not None else a["baseline"],
        baseline_id=baseline.id if baseline is not None else None, threshold=float(a["threshold"]),
        valid=valid, reason=a["reason"], state=a["state"], mac_mean=a["mac_mean"] if valid else None,
        mac=tuple(a["mac"]) if valid else (), positions_m=tuple(a["positions_m"]) if valid else (),
        mode_shapes=tuple(tuple(s) for s in a["mode_shapes"]) if valid else (), run_id=where.run_id,
        f1_hz=None if f1 is None else float(f1), speed_mps=where.speed_mps,
        band_share=None if share is None else float(share),
    )


# -- parsing and checking ------------------------------------------------------------------------


def _bad(what: str, key: str, why: str) -> InputError:
    return InputError(f"{what}: field {key!r} {why}")


def _int(d: dict, key: str, what: str) -> int:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int):
        raise _bad(what, key, f"must be an integer, got {type(v).__name__}")
    return v


@overload
def _str(d: dict, key: str, what: str, optional: Literal[False] = False) -> str: ...
@overload
def _str(d: dict, key: str, what: str, optional: bool) -> str | None: ...
def _str(d: dict, key: str, what: str, optional: bool = False) -> str | None:
    v = d.get(key)
    if v is None and optional:
        return None
    if not isinstance(v, str):
        raise _bad(what, key, f"must be a string, got {type(v).__name__}")
    return v


def _short(d: dict, key: str, what: str) -> str | None:
    """An optional short printable string (the signature fields: a wrong one is for the verifier to report)."""
    v = _str(d, key, what, optional=True)
    if v is not None and not (len(v) <= MAX_SIGNATURE_TEXT and v.isprintable()):
        raise _bad(what, key, f"must be at most {MAX_SIGNATURE_TEXT} printable characters")
    return v


def _run_id(d: dict, what: str) -> str:
    """Optional (records before run ids have none): empty, or 1..64 of [A-Za-z0-9_.-] as in the pass message."""
    v = d.get("run_id", "")
    if not isinstance(v, str) or (v and not RUN_ID.match(v)):
        raise _bad(what, "run_id", f"must be empty or 1..64 letters, digits, '_', '.', '-', got {v!r}"[:200])
    return v


def _number(v, what: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _bad(what, key, f"must hold finite numbers, got {v!r}"[:200])
    return float(v)


def _optional_number(d: dict, key: str, what: str, positive: bool = False) -> float | None:
    """An optional finite number (absent or null: None; records before the field lack it)."""
    v = d.get(key)
    if v is None:
        return None
    x = _number(v, what, key)
    if positive and not x > 0.0:
        raise _bad(what, key, f"must be a number > 0 or null, got {v!r}"[:200])
    return x


def _numbers(d: dict, key: str, what: str) -> tuple[float, ...]:
    v = d.get(key)
    if not isinstance(v, (list, tuple)):
        raise _bad(what, key, f"must be a list, got {type(v).__name__}")
    return tuple(_number(x, what, key) for x in v)


def _shapes(d: dict, what: str, points: int) -> tuple[tuple[float, ...], ...]:
    v = d.get("mode_shapes")
    if not isinstance(v, (list, tuple)):
        raise _bad(what, "mode_shapes", f"must be a list of lists, got {type(v).__name__}")
    shapes = tuple(_numbers({"mode_shapes": s}, "mode_shapes", what) for s in v)
    if any(len(s) != points for s in shapes):
        raise _bad(what, "mode_shapes", f"must hold {points} values per mode (one per position)")
    return shapes


def _parse(d, what: str) -> AssessmentRecord:
    if not isinstance(d, dict):
        raise InputError(f"{what}: not a record (a JSON object), got {type(d).__name__}")
    if d.get("format") != FORMAT:
        raise _bad(what, "format", f"must be {FORMAT!r}, got {d.get('format')!r}"[:200])
    ids = d.get("vehicle_ids")
    if not isinstance(ids, (list, tuple)) or not all(isinstance(x, str) for x in ids):
        raise _bad(what, "vehicle_ids", "must be a list of strings")
    valid = d.get("valid")
    if not isinstance(valid, bool):
        raise _bad(what, "valid", "must be true or false")
    state = _str(d, "state", what)
    if state not in STATES or (state == "invalid") == valid:
        raise _bad(what, "state", f"must be one of {', '.join(STATES)} and 'invalid' exactly when not valid")
    positions = _numbers(d, "positions_m", what)
    mac_mean = d.get("mac_mean")
    rec = AssessmentRecord(
        bridge_id=_str(d, "bridge_id", what), sequence=_int(d, "sequence", what), vehicle_ids=tuple(ids),
        entry_ns=_int(d, "entry_ns", what), exit_ns=_int(d, "exit_ns", what), method=_str(d, "method", what),
        baseline=_str(d, "baseline", what), baseline_id=_str(d, "baseline_id", what, optional=True),
        threshold=_number(d.get("threshold"), what, "threshold"), valid=valid,
        reason=_str(d, "reason", what, optional=True), state=state,
        mac_mean=None if mac_mean is None else _number(mac_mean, what, "mac_mean"), mac=_numbers(d, "mac", what),
        positions_m=positions, mode_shapes=_shapes(d, what, len(positions)),
        key_id=_short(d, "key_id", what), signature=_short(d, "signature", what), run_id=_run_id(d, what),
        f1_hz=_optional_number(d, "f1_hz", what, positive=True), speed_mps=_optional_number(d, "speed_mps", what),
        band_share=_optional_number(d, "band_share", what),
    )
    if rec.band_share is not None and not 0.0 <= rec.band_share <= 1.0:
        raise _bad(what, "band_share", f"must lie in [0, 1] or be null, got {rec.band_share!r}")
    if valid and (rec.mac_mean is None or len(rec.mac) != len(rec.mode_shapes)):
        raise _bad(what, "mac", "must give mac_mean and one MAC per mode shape for a valid pass")
    if "stamp_ns" in d and d["stamp_ns"] != rec.exit_ns:
        raise _bad(what, "stamp_ns", "must equal exit_ns")
    return rec
