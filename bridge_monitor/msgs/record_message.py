"""The ``bridge_monitor/assessment`` message: an AssessmentRecord as a sensor_msgs/JointState (core).

A standard message, so that Foxglove, PlotJuggler, ``ros2 topic echo`` and bags need no custom
interface package (docs/ros.md says why and gives the mapping):

- ``header.stamp`` = the crossing's exit time, ``header.frame_id`` = the bridge id;
- ``name[i]`` / ``position[i]`` pairs hold the numbers: ``format_version``, ``sequence``, ``valid``
  (1/0), ``state_code`` (1 consistent, 0 deviates, -1 invalid, 0.5 undetermined: outside the
  baseline's conditions), ``mac_mean`` (NaN when invalid),
  ``threshold``, ``entry_sec`` / ``entry_nanosec``, ``mac_<mode>``, ``position_<point>`` [m],
  ``shape_<mode>_<point>`` (modes and points 1-based), then ``f1_hz`` [Hz], ``speed_mps`` [m/s] and
  ``band_share`` each only when the record has it (optional when decoding: older messages lack them);
- text fields are names of the form ``<key>=<value>`` with position NaN: ``method``, ``baseline``,
  ``baseline_id`` (empty for the sines), ``reason`` (empty when valid, unless outside the conditions),
  ``vehicle_ids`` (a JSON list),
  ``key_id`` and ``signature`` (empty when unsigned; optional when decoding: older messages lack them),
  then ``run_id`` only when the record has one (optional when decoding).

``velocity`` and ``effort`` stay empty. Numbers are float64, so every value round-trips exactly.
"""

from __future__ import annotations

import json
import math

import numpy as np

from bridge_monitor.errors import InputError
from bridge_monitor.msgs.sensors import TYPESTORE
from bridge_monitor.records.record import FORMAT, AssessmentRecord

TOPIC = "bridge_monitor/assessment"
TYPE = "sensor_msgs/msg/JointState"
VERSION = 1
STATE_CODES = {"consistent": 1.0, "deviates": 0.0, "invalid": -1.0, "undetermined": 0.5}
TEXT_KEYS = ("method", "baseline", "baseline_id", "reason", "vehicle_ids")
SIGNATURE_KEYS = ("key_id", "signature")
_NS = 1_000_000_000
_INT32 = 2**31


def _numbers(r: AssessmentRecord) -> list[tuple[str, float]]:
    sec, nsec = divmod(r.entry_ns, _NS)
    out = [("format_version", VERSION), ("sequence", r.sequence), ("valid", 1.0 if r.valid else 0.0),
           ("state_code", STATE_CODES[r.state]), ("mac_mean", math.nan if r.mac_mean is None else r.mac_mean),
           ("threshold", r.threshold), ("entry_sec", sec), ("entry_nanosec", nsec)]
    out += [(f"mac_{k}", m) for k, m in enumerate(r.mac, start=1)]
    out += [(f"position_{j}", x) for j, x in enumerate(r.positions_m, start=1)]
    out += [(f"shape_{k}_{j}", v) for k, s in enumerate(r.mode_shapes, start=1) for j, v in enumerate(s, start=1)]
    later = (("f1_hz", r.f1_hz), ("speed_mps", r.speed_mps), ("band_share", r.band_share))
    return out + [(k, v) for k, v in later if v is not None]


def _texts(r: AssessmentRecord) -> list[str]:
    vals = {"method": r.method, "baseline": r.baseline, "baseline_id": r.baseline_id or "",
            "reason": r.reason or "", "vehicle_ids": json.dumps(list(r.vehicle_ids)),
            "key_id": r.key_id or "", "signature": r.signature or ""}
    return [f"{k}={vals[k]}" for k in TEXT_KEYS + SIGNATURE_KEYS] + ([f"run_id={r.run_id}"] if r.run_id else [])


def _time(ns: int):
    sec, nsec = divmod(int(ns), _NS)
    if not -_INT32 <= sec < _INT32:
        raise ValueError(f"stamp {ns} ns does not fit builtin_interfaces/Time")
    return TYPESTORE.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def to_message(r: AssessmentRecord):
    """The record as a rosbags JointState object."""
    T = TYPESTORE.types
    nums, texts = _numbers(r), _texts(r)
    _time(r.entry_ns)  # the entry must fit a Time as well
    header = T["std_msgs/msg/Header"](stamp=_time(r.exit_ns), frame_id=r.bridge_id)
    position = np.array([float(v) for _, v in nums] + [math.nan] * len(texts), dtype=np.float64)
    empty = np.zeros(0, dtype=np.float64)
    return T[TYPE](header=header, name=[k for k, _ in nums] + texts, position=position, velocity=empty, effort=empty)


def to_cdr(r: AssessmentRecord) -> bytes:
    """CDR bytes of the record's message (what the estimator publishes raw)."""
    return bytes(TYPESTORE.serialize_cdr(to_message(r), TYPE))


def _whole(fields: dict, key: str) -> int:
    v = fields.get(key)
    if v is None or not math.isfinite(v) or v != int(v):
        raise InputError(f"assessment message: {key} must be a whole number, got {v!r}")
    return int(v)


def _split(msg) -> tuple[dict[str, float], dict[str, str]]:
    """(numbers by name, texts by key) of a JointState; InputError on a malformed one."""
    if len(msg.position) != len(msg.name):
        raise InputError(f"assessment message: {len(msg.name)} names but {len(msg.position)} positions")
    nums: dict[str, float] = {}
    texts: dict[str, str] = {}
    for name, value in zip(msg.name, msg.position, strict=True):
        key, eq, text = name.partition("=")
        if key in (texts if eq else nums):
            raise InputError(f"assessment message: {key!r} given twice")
        if eq:
            texts[key] = text
        else:
            nums[key] = float(value)
    return nums, texts


def _series(nums: dict, prefix: str) -> list[float]:
    out, k = [], 1
    while f"{prefix}{k}" in nums:
        out.append(nums[f"{prefix}{k}"])
        k += 1
    return out


def from_message(msg) -> AssessmentRecord:
    """The AssessmentRecord of a JointState made by ``to_message`` (checked completely)."""
    nums, texts = _split(msg)
    missing = [k for k in TEXT_KEYS if k not in texts]
    if missing or _whole(nums, "format_version") != VERSION:
        raise InputError(f"assessment message: not a {FORMAT} record (format_version {nums.get('format_version')}, "
                         f"missing {', '.join(missing) or 'nothing'})")
    try:
        ids = json.loads(texts["vehicle_ids"])
    except (ValueError, RecursionError):  # RecursionError: nesting beyond the stack
        raise InputError("assessment message: vehicle_ids is not a JSON list") from None
    codes: dict[float | None, str] = {v: k for k, v in STATE_CODES.items()}  # looked up by a number or None
    mac_mean = nums.get("mac_mean", math.nan)
    mac = _series(nums, "mac_")
    shapes = [_series(nums, f"shape_{k}_") for k in range(1, len(mac) + 1)]
    d = {"format": FORMAT, "bridge_id": msg.header.frame_id, "sequence": _whole(nums, "sequence"),
         "vehicle_ids": ids, "entry_ns": _whole(nums, "entry_sec") * _NS + _whole(nums, "entry_nanosec"),
         "exit_ns": msg.header.stamp.sec * _NS + msg.header.stamp.nanosec, "method": texts["method"],
         "baseline": texts["baseline"], "baseline_id": texts["baseline_id"] or None,
         "threshold": nums.get("threshold"), "valid": _whole(nums, "valid") == 1,
         "reason": texts["reason"] or None, "state": codes.get(nums.get("state_code")),
         "mac_mean": None if math.isnan(mac_mean) else mac_mean, "mac": mac,
         "positions_m": _series(nums, "position_"), "mode_shapes": shapes,
         "key_id": texts.get("key_id") or None, "signature": texts.get("signature") or None,
         "run_id": texts.get("run_id", ""), "f1_hz": nums.get("f1_hz"), "speed_mps": nums.get("speed_mps"),
         "band_share": nums.get("band_share")}
    return AssessmentRecord.from_dict(d, "assessment message")


def from_cdr(data) -> AssessmentRecord:
    """Decode and check the CDR bytes of a ``bridge_monitor/assessment`` message."""
    try:
        msg = TYPESTORE.deserialize_cdr(bytes(data), TYPE)
    except Exception as exc:  # rosbags raises several kinds on truncated or garbage bytes
        raise InputError(f"assessment message: not a {TYPE} in CDR ({type(exc).__name__})") from None
    return from_message(msg)
