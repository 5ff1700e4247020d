"""The estimated mode shapes against the baseline, as a PNG (matplotlib, Agg, no GUI)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation.assessment import Assessment
from bridge_monitor.estimation.baseline import Baseline, sine_baseline


def _normalised(values: np.ndarray) -> np.ndarray:
    """Scaled so that the largest-magnitude value is +1 (Eq. 25's normalisation)."""
    return values / values[np.argmax(np.abs(values))]


def plot_mode_shapes(assessments: list[Assessment], path: str | Path, baseline: Baseline | None = None,
                     length: float | None = None) -> Path:
    """One panel per mode: every valid pass's estimated shape (points at the fixed points, zero at the
    supports) and the baseline (sines drawn as curves). Raises BridgeMonitorError when nothing is valid."""
    from bridge_monitor.studies.output import new_figure, save_figure  # matplotlib only when plotting

    valid = [a for a in assessments if a.valid]
    if not valid:
        raise BridgeMonitorError("--plot: no valid assessment to draw")
    pos = np.asarray(valid[0].positions_m, dtype=float)
    n_modes = len(valid[0].mode_shapes)
    span = float(length) if length is not None else float(pos[-1] + pos[0])  # equally spaced fixed points
    base = baseline or sine_baseline(pos, span, n_modes)
    fig = new_figure(3.2 * n_modes, 3.0)
    axes = fig.subplots(1, n_modes, squeeze=False)[0]
    x_ends = np.concatenate([[0.0], pos, [span]])
    for mode, ax in enumerate(axes):
        ref = base.shapes[:, mode]
        if base.source == "sine":
            xs = np.linspace(0.0, span, 301)
            curve = np.sin((mode + 1) * np.pi * xs / span)
            ax.plot(xs, curve / ref[np.argmax(np.abs(ref))], color="0.4", lw=1.2, label="baseline (sine)")
        else:
            ax.plot(x_ends, np.concatenate([[0.0], _normalised(ref), [0.0]]), "s--", color="0.4", label="baseline")
        for k, a in enumerate(valid):
            est = np.asarray(a.mode_shapes[mode], dtype=float)
            est = est * np.sign(est @ ref or 1.0)  # the sign of a shape is arbitrary: align it with the baseline
            ax.plot(x_ends, np.concatenate([[0.0], _normalised(est), [0.0]]), "o-", color="tab:red",
                    alpha=1.0 if len(valid) == 1 else 0.35, label="estimated" if k == 0 else None)
        mac = float(np.mean([a.mac[mode] for a in valid]))
        ax.set_title(f"mode {mode + 1}: MAC {mac:.4f}" + (f" (mean of {len(valid)})" if len(valid) > 1 else ""))
        ax.set_xlabel("x [m]")
        ax.axhline(0.0, color="0.8", lw=0.8)
        ax.set_xlim(0.0, span)
    axes[0].set_ylabel("normalised shape")
    axes[0].legend(loc="best", fontsize=8)
    out = Path(path)
    try:
        save_figure(fig, out)
    except OSError as exc:
        raise BridgeMonitorError(f"--plot: cannot write {out}: {exc.strerror or exc}") from None
    return out
