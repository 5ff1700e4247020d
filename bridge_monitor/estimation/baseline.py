"""Baseline mode shapes: sines sin(l pi x / L) at the fixed points, or a stored first assessment (JSON)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bridge_monitor.errors import InputError

#: Fixed points of a baseline and of a pass must agree to this [m].
POSITION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Baseline:
    """positions_m (n,), shapes (n, n_modes) with shapes[:, l] the mode l+1, and where they came from."""

    positions_m: np.ndarray
    shapes: np.ndarray
    source: str = "sine"

    @property
    def mode_count(self) -> int:
        return self.shapes.shape[1]

    def mismatch(self, positions_m: np.ndarray, mode_count: int) -> str | None:
        """Why this baseline cannot be compared with shapes at positions_m (None when it can)."""
        pos = np.asarray(positions_m, dtype=float)
        if len(pos) != len(self.positions_m) or np.max(np.abs(pos - self.positions_m)) > POSITION_TOLERANCE:
            return (
                f"baseline {self.source} has points {_fmt(self.positions_m)} m but the pass's fixed points are "
                f"{_fmt(pos)} m"
            )
        if mode_count != self.mode_count:
            return f"baseline {self.source} has {self.mode_count} modes but the pass gives {mode_count}"
        return None


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def sine_baseline(positions_m, length: float, mode_count: int | None = None) -> Baseline:
    """Simply supported beam modes sin(l pi x / L), l = 1..mode_count, at positions_m."""
    pos = np.asarray(positions_m, dtype=float)
    n = len(pos) if mode_count is None else int(mode_count)
    shapes = np.sin(np.outer(pos, np.arange(1, n + 1)) * math.pi / length)
    return Baseline(pos, shapes, "sine")


def save_baseline(assessment, path) -> None:
    """Store a valid Assessment's positions and mode shapes as a baseline JSON file."""
    if not assessment.valid:
        raise InputError(f"cannot save an invalid assessment as a baseline: {assessment.reason}")
    doc = {
        "format": "bridge_monitor.baseline/1",
        "positions_m": [float(v) for v in assessment.positions_m],
        "mode_shapes": [[float(v) for v in shape] for shape in assessment.mode_shapes],
        "mac_mean": float(assessment.mac_mean),
        "sequence": int(assessment.sequence),
    }
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")


def load_baseline(path) -> Baseline:
    """Read a baseline JSON (save_baseline's format, or any Assessment JSON). InputError when unusable."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except OSError as exc:
        raise InputError(f"cannot read baseline {p}: {exc.strerror or exc}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"baseline {p} is not valid JSON (line {exc.lineno}: {exc.msg})") from exc
    if not isinstance(doc, dict) or "positions_m" not in doc or "mode_shapes" not in doc:
        raise InputError(f"baseline {p} needs 'positions_m' and 'mode_shapes'")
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
    return Baseline(pos, shapes.T.copy(), str(p))
