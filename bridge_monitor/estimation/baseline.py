"""Baseline mode shapes: sines sin(l pi x / L), a stored first assessment, or shapes learned from healthy passes.

A learned baseline (format ``bridge_monitor.baseline/2``, ``learn_baseline``) splits the healthy
passes in two: the mean of one half's normalised mode shapes (signs aligned to the sines first, the mean
normalised again as Eq. 25 does) is the baseline; the other half's averaged MACs (Eq. 29) against it are
the healthy distribution, and the threshold at a requested false-alarm rate is an order statistic of
those (``order_statistic_threshold``). Held-out MACs are what fresh passes give; a pass's MAC against a
mean that contains it is biased high.

The distribution holds for passes like the training passes: a learned baseline also stores the range of
the conditions they were driven under (``conditions``: speed, temperature, truck mass), and a pass
outside them is not judged against it (``conditions.judge``). A file without that key (written before
it existed) loads with no conditions: its passes are not checked, and their records say so.

Each held-out MAC's own conditions are stored too (``healthy_conditions``, same order as
``healthy_macs``), so that new passes are judged against the healthy MACs of passes at a similar speed
(``comparable``). A file without them loads as before: its healthy MACs are pooled, and the decision's
summary says so.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bridge_monitor.errors import InputError
from bridge_monitor.safe_input import read_bytes

from . import comparable
from .conditions import TOLERANCES, Conditions, Coverage, coverage_of
from .modal_frequency import FrequencyReference, share_fits
from .step4_mode_shapes import mac_matrix, normalise_columns, pair_modes

#: Fixed points of a baseline and of a pass must agree to this [m].
POSITION_TOLERANCE = 1e-6
#: Bridge lengths of a baseline and of a pass must agree to this [m].
LENGTH_TOLERANCE = 1e-6
FORMAT_1 = "bridge_monitor.baseline/1"
FORMAT_2 = "bridge_monitor.baseline/2"
#: A baseline file larger than this is refused before it is read [bytes].
MAX_FILE_BYTES = 16 * 1024 * 1024


@dataclass(frozen=True)
class Baseline:
    """Reference mode shapes at the fixed points, and where they came from.

    Attributes
    ----------
    positions_m : ndarray, shape (n,)
        The fixed points [m], bridge frame.
    shapes : ndarray, shape (n, n_modes)
        ``shapes[:, l]`` is mode l + 1 (any scale; the MAC is scale-invariant).
    source : str
        ``sine``, ``learned`` or the file it was read from.
    healthy_macs : ndarray, shape (N,), optional
        A learned baseline's out-of-sample averaged MACs of its healthy passes.
    threshold, false_alarm : float, optional
        The learned threshold on the averaged MAC at that false-alarm rate.
    bridge_length : float, optional
        [m] it was built for.
    method : str, optional
        The estimator method it was built with.
    id : str, optional
        Content hash of the file.
    info : dict
        Everything else stored.
    conditions : Coverage, optional
        The conditions of a learned baseline's training passes (None: not recorded, nothing is checked).
    healthy_conditions : tuple of Conditions, optional
        The conditions of each held-out pass, in the order of ``healthy_macs`` (None: not recorded, the
        healthy MACs are pooled).
    frequency : FrequencyReference, optional
        A learned baseline's healthy f1 distribution (``modal_frequency``; None: not recorded, the frequency
        statistic is not used).
    """

    positions_m: np.ndarray
    shapes: np.ndarray
    source: str = "sine"
    healthy_macs: np.ndarray | None = None
    threshold: float | None = None
    false_alarm: float | None = None
    bridge_length: float | None = None
    method: str | None = None
    id: str | None = None
    info: dict = field(default_factory=dict)
    conditions: Coverage | None = None
    healthy_conditions: tuple[Conditions, ...] | None = None
    frequency: FrequencyReference | None = None

    @property
    def healthy_speeds(self) -> np.ndarray | None:
        """The measured speed [m/s] of each healthy MAC, shape (N,); None when not recorded for every one."""
        hc = self.healthy_conditions
        if hc is None or self.healthy_macs is None or any(c.speed is None for c in hc):
            return None
        return np.array([c.speed for c in hc], dtype=float)

    def threshold_at(self, speed: float) -> tuple[float, dict, str | None]:
        """The learned threshold for a pass at ``speed`` [m/s]: the order statistic of the healthy MACs at speeds
        within ``comparable.SPEED_WINDOW`` of it (needs ``healthy_speeds`` and ``false_alarm``).

        Returns
        -------
        (threshold, reference, reason) : float, dict and str or None
            ``reference`` says which healthy MACs (speed range, count); ``reason`` is None, or why there is no
            threshold at that speed (too few comparable healthy MACs; the threshold is then the pooled one,
            unused: the pass is ``undetermined``).
        """
        speeds = self.healthy_speeds
        assert speeds is not None and self.healthy_macs is not None and self.false_alarm is not None
        ref = comparable.threshold_reference(speeds, speed)
        doc = {"healthy_macs": len(ref.index), "of": len(speeds), "speed_min_mps": ref.low, "speed_max_mps": ref.high}
        need = minimum_passes(self.false_alarm)
        if len(ref.index) < need:
            return float(self.threshold or 0.0), doc, (
                f"only {len(ref.index)} healthy MACs {ref.label} ({ref.low:.2f}-{ref.high:.2f} m/s); a "
                f"{self.false_alarm:g} false-alarm threshold needs {need}")
        threshold, k = order_statistic_threshold(self.healthy_macs[ref.index], self.false_alarm)
        return threshold, doc | {"threshold": threshold, "order_statistic_k": k}, None

    @property
    def mode_count(self) -> int:
        """n_modes."""
        return self.shapes.shape[1]

    def mismatch(self, positions_m: np.ndarray, mode_count: int) -> str | None:
        """Why this baseline cannot be compared with ``mode_count`` shapes at ``positions_m`` (n,) [m].

        Returns None when it can, else the reason (the Assessment's reason).
        """
        pos = np.asarray(positions_m, dtype=float)
        if len(pos) != len(self.positions_m) or np.max(np.abs(pos - self.positions_m)) > POSITION_TOLERANCE:
            return (
                f"baseline {self.source} has points {_fmt(self.positions_m)} m but the pass's fixed points are "
                f"{_fmt(pos)} m"
            )
        if mode_count != self.mode_count:
            return f"baseline {self.source} has {self.mode_count} modes but the pass gives {mode_count}"
        return None

    def incompatibility(self, bridge_length: float, method: str) -> str | None:
        """Why a pass over a bridge of ``bridge_length`` estimated with ``method`` cannot use this baseline (its
        method's own settings: ``settings_problem``, checked once when the ``Assessor`` is built)."""
        if self.bridge_length is not None and abs(float(bridge_length) - self.bridge_length) > LENGTH_TOLERANCE:
            return (f"baseline {self.source} was built for a {self.bridge_length:g} m bridge, "
                    f"the pass is over a {float(bridge_length):g} m bridge")
        if self.method is not None and method != self.method:
            return f"baseline {self.source} was built with estimator method {self.method!r}, not {method!r}"
        return None

    def settings_problem(self, config) -> str | None:
        """Why passes estimated with ``config`` (an ``EstimatorConfig`` of this baseline's method) are not
        comparable with this baseline's healthy passes: a setting of the method's own (``frequency.stages``,
        ``robust.smoothing``, ...) differs from the one the baseline was built with, defaults filled in on both
        sides. None when they agree, or when the baseline does not record its configuration
        (``info["estimator_config"]``, written by ``baseline build``)."""
        recorded = self.info.get("estimator_config")
        settings = recorded.get("settings") if isinstance(recorded, dict) else None
        method = config.method
        if not isinstance(settings, dict) or self.method != method:
            return None
        own = {k: v for k, v in settings.items() if isinstance(k, str) and k.startswith(method + ".")}
        try:
            then = type(config)(method=method).with_settings(own).settings_of(method)
        except InputError as exc:
            return f"baseline {self.source}: its {method} settings cannot be read ({exc})"
        now = config.settings_of(method)
        differ = [k for k in sorted(set(then) | set(now)) if then.get(k) != now.get(k)]
        if not differ:
            return None
        built = ", ".join(f"{method}.{k}={then.get(k)!r}" for k in differ)
        used = ", ".join(f"{method}.{k}={now.get(k)!r}" for k in differ)
        return (f"baseline {self.source} was built with {built}, but the passes are estimated with {used} "
                f"(its statistics would not be comparable: build the baseline with the same settings)")


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def sine_baseline(positions_m, length: float, mode_count: int | None = None) -> Baseline:
    """Simply supported beam modes sin(l pi x / L), l = 1..mode_count, at positions_m.

    Parameters
    ----------
    positions_m : array_like, shape (n,)
        [m], bridge frame.
    length : float
        L [m].
    mode_count : int, optional
        Default n.

    Returns
    -------
    Baseline
        shapes (n, mode_count), source ``sine``.
    """
    pos = np.asarray(positions_m, dtype=float)
    n = len(pos) if mode_count is None else int(mode_count)
    shapes = np.sin(np.outer(pos, np.arange(1, n + 1)) * math.pi / length)
    return Baseline(pos, shapes, "sine")


# -- learning from healthy passes ----------------------------------------------------------------


def aligned_shapes(shape_sets, reference) -> np.ndarray:
    """Each pass's shapes normalised (Eq. 25), each column's sign turned towards ``reference``.

    Parameters
    ----------
    shape_sets : array_like, shape (N, n, n_modes)
        N passes' shapes.
    reference : array_like, shape (n, n_modes)

    Returns
    -------
    ndarray, shape (N, n, n_modes)
    """
    s = np.asarray(shape_sets, dtype=float)
    s = np.stack([normalise_columns(x) for x in s])
    dots = np.einsum("kpm,pm->km", s, np.asarray(reference, dtype=float))
    return s * np.where(dots < 0, -1.0, 1.0)[:, None, :]


def split_passes(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the shape half (even: 0, 2, ...) and of the distribution half (odd) of ``count`` passes."""
    idx = np.arange(count)
    return idx[0::2], idx[1::2]


def held_out_macs(aligned: np.ndarray, mean_shapes: np.ndarray, pairing: str = "index") -> np.ndarray:
    """Averaged MAC (Eq. 29) of each held-out pass's shapes against ``mean_shapes``.

    Exactly what the estimator gives those passes against the stored baseline, and, given the stored
    shapes, distributed as a fresh healthy pass's MAC (the passes are independent of the mean).

    Parameters
    ----------
    aligned : ndarray, shape (N, n, n_modes)
        The held-out passes' shapes (``aligned_shapes``).
    mean_shapes : ndarray, shape (n, n_modes)
    pairing : str
        ``index`` or ``best`` (step4_mode_shapes.pair_modes).

    Returns
    -------
    ndarray, shape (N,)
        MACs in [0, 1].
    """
    n_modes = mean_shapes.shape[1]
    out = np.empty(len(aligned))
    for k, shapes in enumerate(aligned):
        macs = mac_matrix(shapes, mean_shapes)
        order = pair_modes(macs, pairing)
        out[k] = float(np.mean(macs[order, np.arange(n_modes)]))
    return out


def minimum_passes(false_alarm: float) -> int:
    """Fewest healthy passes N for which the order-statistic threshold exists: floor(a (N + 1)) >= 1."""
    n = math.ceil(1.0 / false_alarm) - 1
    while math.floor(false_alarm * (n + 1) + 1e-12) < 1:
        n += 1
    return n


def order_statistic_threshold(macs, false_alarm: float) -> tuple[float, int]:
    """Threshold = the k-th smallest of N healthy MACs, k = floor(false_alarm (N + 1)).

    For a fresh pass exchangeable with the N healthy ones, P(MAC < X_(k)) = k / (N + 1) <= false_alarm
    exactly, whatever the MAC's distribution (bounded, skewed).

    Parameters
    ----------
    macs : array_like, shape (N,)
        Healthy averaged MACs.
    false_alarm : float
        In (0, 1).

    Returns
    -------
    (threshold, k) : float and int

    Raises
    ------
    InputError
        With fewer than ``minimum_passes`` passes (no such k).
    """
    x = np.sort(np.asarray(macs, dtype=float))
    if not 0.0 < false_alarm < 1.0:
        raise InputError(f"false-alarm rate must lie in (0, 1), got {false_alarm}")
    k = math.floor(false_alarm * (len(x) + 1) + 1e-12)
    if k < 1:
        raise InputError(f"a {false_alarm:g} false-alarm threshold needs at least {minimum_passes(false_alarm)} "
                         f"valid healthy passes, got {len(x)}")
    return float(x[k - 1]), k


def learn_baseline(assessments, bridge_length: float, false_alarm: float = 0.05, pairing: str = "index",
                   method: str = "paper", info: dict | None = None, conditions=None) -> Baseline:
    """A learned baseline from healthy passes' Assessments (invalid ones are skipped).

    The valid passes are split alternately (``split_passes``). Mean shapes: the even half's shapes
    sign-aligned to the sines, averaged and normalised (Eq. 25). Distribution: the odd half's MACs against
    those shapes (``held_out_macs``). Threshold: ``order_statistic_threshold`` of that distribution.

    Parameters
    ----------
    assessments : iterable of Assessment
        Healthy passes, all at the same fixed points with the same modes.
    bridge_length : float
        L [m].
    false_alarm : float
        Wanted false-alarm rate of the threshold, in (0, 1).
    pairing : str
        Mode pairing of the held-out MACs.
    method : str
        The estimator method that made the Assessments.
    info : dict, optional
        Stored with the baseline.
    conditions : sequence of Conditions, optional
        Each Assessment's pass conditions (same order); the valid passes' range is stored
        (``conditions.coverage_of``), and each held-out pass's own (``healthy_conditions``). None: no
        conditions recorded.

    Returns
    -------
    Baseline
        source ``learned``, with healthy_macs, threshold, false_alarm, bridge_length, method and conditions.
    """
    assessments = list(assessments)
    if conditions is not None:
        conditions = list(conditions)
        if len(conditions) != len(assessments):
            raise ValueError(f"{len(conditions)} conditions for {len(assessments)} assessments")
        valid_conditions = [c for a, c in zip(assessments, conditions, strict=True) if a.valid]
        coverage = coverage_of(valid_conditions)
    valid = [a for a in assessments if a.valid]
    if len(valid) < 2:
        raise InputError(f"a learned baseline needs at least 2 valid passes, got {len(valid)}")
    pos = np.asarray(valid[0].positions_m, dtype=float)
    shapes = [np.asarray(a.mode_shapes, dtype=float).T for a in valid]  # (n, modes) each
    for a, s in zip(valid, shapes, strict=True):
        if len(a.positions_m) != len(pos) or np.max(np.abs(np.asarray(a.positions_m) - pos)) > POSITION_TOLERANCE \
                or s.shape != shapes[0].shape:
            raise InputError(f"pass {a.sequence} has other fixed points or modes than pass {valid[0].sequence}")
    reference = sine_baseline(pos, bridge_length, shapes[0].shape[1]).shapes
    aligned = aligned_shapes(shapes, reference)
    shape_half, mac_half = split_passes(len(valid))
    mean = normalise_columns(aligned[shape_half].mean(axis=0))
    macs = held_out_macs(aligned[mac_half], mean, pairing)
    try:
        threshold, k = order_statistic_threshold(macs, false_alarm)
    except InputError:
        raise InputError(f"a {false_alarm:g} false-alarm baseline needs at least {2 * minimum_passes(false_alarm)} "
                         f"valid healthy passes (half for the shapes, half for the MAC distribution), "
                         f"got {len(valid)}") from None
    meta = dict(info or {})
    meta |= {"threshold_estimator": {"name": "order statistic", "k": k, "n": len(macs),
                                     "expected_false_alarm": k / (len(macs) + 1)},
             "healthy_mac_kind": "held out: odd passes against the mean shapes of the even passes",
             "pairing": pairing,
             "passes": {"valid": len(valid), "invalid": len(assessments) - len(valid),
                        "shapes_from": len(shape_half), "macs_from": len(mac_half)} | meta.get("passes", {})}
    freqs = [a.frequencies_hz[0] if a.frequencies_hz else math.nan for a in valid]
    shares = [math.nan if a.band_share is None else a.band_share for a in valid]
    each = None if conditions is None else tuple(valid_conditions[i] for i in mac_half)
    return Baseline(pos, mean, "learned", macs, threshold, false_alarm, float(bridge_length), method, None, meta,
                    None if conditions is None else coverage, each,
                    learn_frequency_reference(freqs, false_alarm, shares))


# -- files ---------------------------------------------------------------------------------------


def learn_frequency_reference(frequencies_hz, false_alarm: float, shares=None) -> FrequencyReference | None:
    """The healthy f1 distribution of a learned baseline (beyond the paper), split as the MACs are (``split_passes``).

    Parameters
    ----------
    frequencies_hz : array_like, shape (N,)
        f1 of each valid healthy pass [Hz], NaN where it has none.
    false_alarm : float
        Wanted single-pass false-alarm rate, in (0, 1).
    shares : array_like of shape (N,), optional
        Each pass's energy share (``Assessment.band_share``), NaN where it has none; kept only when every pass
        has one and the healthy f1 lies below the share's split (``share_fits``).

    Returns
    -------
    FrequencyReference or None
        None when a pass has no frequency or the held-out half is too small for the order statistic.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.size < 2 or not np.all(np.isfinite(f)):
        return None
    center_half, held_half = split_passes(f.size)
    center = float(np.median(f[center_half]))
    dev = np.abs(f[held_half] - center)
    try:
        neg, _ = order_statistic_threshold(-dev, false_alarm)  # the k-th largest deviation
    except InputError:
        return None
    sh = None if shares is None else np.asarray(shares, dtype=float)
    keep = sh is not None and sh.shape == f.shape and bool(np.all(np.isfinite(sh))) and share_fits(f) is None
    return FrequencyReference(center, dev, float(-neg), float(false_alarm), f, sh if keep else None)


def save_baseline(assessment, path) -> None:
    """Store a valid Assessment's positions [m] and mode shapes as a baseline JSON file (format 1) at ``path``."""
    if not assessment.valid:
        raise InputError(f"cannot save an invalid assessment as a baseline: {assessment.reason}")
    doc = {
        "format": FORMAT_1,
        "positions_m": [float(v) for v in assessment.positions_m],
        "mode_shapes": [[float(v) for v in shape] for shape in assessment.mode_shapes],
        "mac_mean": float(assessment.mac_mean),
        "sequence": int(assessment.sequence),
    }
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")


def save_learned_baseline(baseline: Baseline, path) -> str:
    """Write a learned baseline as ``bridge_monitor.baseline/2`` JSON; returns its id (content hash)."""
    if (baseline.healthy_macs is None or baseline.threshold is None or baseline.false_alarm is None
            or baseline.bridge_length is None):
        raise ValueError(f"baseline {baseline.source} is not a learned baseline (no healthy MACs, threshold or length)")
    doc = {
        "format": FORMAT_2,
        "positions_m": [float(v) for v in baseline.positions_m],
        "mode_shapes": [[float(v) for v in baseline.shapes[:, j]] for j in range(baseline.mode_count)],
        "bridge_length_m": float(baseline.bridge_length),
        "method": baseline.method,
        "false_alarm": float(baseline.false_alarm),
        "threshold": float(baseline.threshold),
        "healthy_macs": [float(v) for v in baseline.healthy_macs],
    }
    if baseline.conditions is not None:
        doc["conditions"] = baseline.conditions.to_dict()
    if baseline.healthy_conditions is not None:
        doc["healthy_conditions"] = [c.to_dict() for c in baseline.healthy_conditions]
    if baseline.frequency is not None:
        doc["frequency"] = baseline.frequency.to_dict()
    doc |= {k: json_numbers(v) for k, v in baseline.info.items() if k not in doc}
    data = (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode()
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, p)
    except OSError as exc:
        raise InputError(f"cannot write baseline {p}: {exc.strerror or exc}") from exc
    return content_id(data)


def json_numbers(value):
    """JSON has no inf or NaN: in the description (scenario, config) they are written as the strings
    "inf", "-inf" and "nan", which YAML 1.2 and Python's float() read back."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: json_numbers(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_numbers(v) for v in value]
    return value


def content_id(data: bytes) -> str:
    """The id of a baseline file: the first 16 hex digits of the SHA-256 of its bytes."""
    return hashlib.sha256(data).hexdigest()[:16]


def load_baseline(path) -> Baseline:
    """Read a baseline JSON (format 1 or 2, or any Assessment JSON).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Baseline
        positions (n,) [m], shapes (n, n_modes); the learned fields for format 2.

    Raises
    ------
    InputError
        When the file is unusable (one line naming the file and the key).
    """
    p = Path(path)
    data = read_bytes(p, "baseline", MAX_FILE_BYTES)
    try:
        doc = json.loads(data.decode("utf-8"), parse_int=_json_int)
    except UnicodeDecodeError:
        raise InputError(f"baseline {p} is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"baseline {p} is not valid JSON (line {exc.lineno}: {exc.msg})") from exc
    except RecursionError:  # nesting beyond the stack
        raise InputError(f"baseline {p} is not usable JSON (nested too deeply)") from None
    if not isinstance(doc, dict) or "positions_m" not in doc or "mode_shapes" not in doc:
        raise InputError(f"baseline {p} needs 'positions_m' and 'mode_shapes'")
    fmt = doc.get("format")
    if fmt is not None and fmt not in (FORMAT_1, FORMAT_2):
        raise InputError(f"baseline {p}: unsupported format {fmt!r} (known: {FORMAT_1}, {FORMAT_2})")
    pos, shapes = _shapes(doc, p)
    base = Baseline(pos, shapes, str(p), id=content_id(data))
    if fmt == FORMAT_2:
        base = _learned_fields(doc, base, p)
    return base


def _json_int(text: str) -> int | float:
    """A JSON integer; one of more than 300 digits as a float (inf beyond ~1.8e308), which the finiteness
    checks refuse, instead of an int that no float conversion accepts (OverflowError, ValueError)."""
    return int(text) if len(text) <= 300 else float(text)


def _shapes(doc: dict, p: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        pos = np.asarray(doc["positions_m"], dtype=float)
        shapes = np.asarray(doc["mode_shapes"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"baseline {p}: positions_m and mode_shapes must be numbers ({exc})") from exc
    if pos.ndim != 1 or len(pos) == 0:
        raise InputError(f"baseline {p}: positions_m must be a non-empty list of numbers")
    if shapes.ndim != 2 or shapes.shape[1] != len(pos):
        raise InputError(
            f"baseline {p}: mode_shapes must be one list of {len(pos)} values per mode, got shape {shapes.shape}"
        )
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(shapes))):
        raise InputError(f"baseline {p}: values must be finite")
    if np.any(np.all(shapes == 0, axis=1)):
        raise InputError(f"baseline {p}: a mode shape is all zeros")
    return pos, shapes.T.copy()


def _number(doc: dict, key: str, p: Path, low: float, high: float, low_open: bool = False) -> float:
    v = doc.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"baseline {p}: {key} must be a finite number, got {v!r}")
    if v < low or v > high or (low_open and v == low):
        raise InputError(f"baseline {p}: {key} must lie in {'(' if low_open else '['}{low:g}, {high:g}], got {v!r}")
    return float(v)


def _learned_fields(doc: dict, base: Baseline, p: Path) -> Baseline:
    """The format-2 keys, checked."""
    length = _number(doc, "bridge_length_m", p, 0.0, math.inf, low_open=True)
    threshold = _number(doc, "threshold", p, 0.0, 1.0)
    false_alarm = _number(doc, "false_alarm", p, 0.0, 1.0, low_open=True)
    method = doc.get("method")
    if not isinstance(method, str) or not method:
        raise InputError(f"baseline {p}: method must be a non-empty string, got {method!r}")
    macs = doc.get("healthy_macs")
    try:
        macs = np.asarray(macs, dtype=float)
    except (TypeError, ValueError):
        macs = np.empty((0, 0))
    if macs.ndim != 1 or len(macs) < 2 or not np.all(np.isfinite(macs)) or np.any((macs < 0) | (macs > 1)):
        raise InputError(f"baseline {p}: healthy_macs must be a list of at least 2 numbers in [0, 1]")
    coverage = Coverage.from_dict(doc["conditions"], f"baseline {p}") if "conditions" in doc else None
    each = _healthy_conditions(doc["healthy_conditions"], len(macs), p) if "healthy_conditions" in doc else None
    freq = FrequencyReference.from_dict(doc["frequency"], f"baseline {p}") if "frequency" in doc else None
    known = {"format", "positions_m", "mode_shapes", "bridge_length_m", "threshold", "false_alarm", "method",
             "healthy_macs", "conditions", "healthy_conditions", "frequency"}
    info = {k: v for k, v in doc.items() if k not in known}
    return Baseline(base.positions_m, base.shapes, base.source, macs, threshold, false_alarm, length, method,
                    base.id, info, coverage, each, freq)


def _healthy_conditions(items, count: int, p: Path) -> tuple[Conditions, ...]:
    """``healthy_conditions``: one {condition key: number or null} per healthy MAC, checked."""
    if not isinstance(items, list) or len(items) != count:
        raise InputError(f"baseline {p}: healthy_conditions must be a list of {count} entries, one per healthy MAC")
    keys = {TOLERANCES[n][0]: n for n in TOLERANCES}
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict) or set(item) - set(keys):
            raise InputError(f"baseline {p}: healthy_conditions[{i}] must be a mapping of {', '.join(keys)}, "
                             f"got {item!r}")
        values = {}
        for key, v in item.items():
            ok = v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))
            if not ok:
                raise InputError(f"baseline {p}: healthy_conditions[{i}].{key} must be a finite number or null, "
                                 f"got {v!r}")
            values[keys[key]] = None if v is None else float(v)
        out.append(Conditions(**values))
    return tuple(out)
