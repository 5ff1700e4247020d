"""Shared by the Fig. 12 studies (roughness, speed, mass): averaged MAC against the correlation degree F."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import stats

from bridge_monitor.figures import new_figure, save_figure
from bridge_monitor.studies.base import STATE_COLOURS, STATE_LABELS
from bridge_monitor.studies.output import fmt, md_table

MARKERS = "os^Dv<>Ph*"


def scatter_mac_f(rows: list[dict], out: Path, fname: str, title: str, group: str, annotate: str | None = None) -> str:
    """MAC vs F (log x when F spans more than a decade); colour = state, marker = ``group`` value."""
    fig = new_figure(7.5, 5)
    ax = fig.subplots()
    groups = sorted({r[group] for r in rows}, key=lambda v: (isinstance(v, str), v))
    for r in rows:
        m = MARKERS[groups.index(r[group]) % len(MARKERS)]
        ax.plot(r["F"], r["mac_mean"], m, color=STATE_COLOURS[r["state"]], ms=7, mfc="none", mew=1.5)
        if annotate:
            ax.annotate(
                str(r[annotate]), (r["F"], r["mac_mean"]), fontsize=7, xytext=(4, 2), textcoords="offset points"
            )
    fs = np.array([r["F"] for r in rows], dtype=float)
    fs = fs[np.isfinite(fs) & (fs > 0)]
    if fs.size and fs.max() / fs.min() > 10:
        ax.set_xscale("log")
    for s in sorted({r["state"] for r in rows}):
        ax.plot([], [], "o", color=STATE_COLOURS[s], label=STATE_LABELS[s])
    if len(groups) > 1:
        for g in groups:
            ax.plot([], [], MARKERS[groups.index(g) % len(MARKERS)], color="k", mfc="none", label=f"{group} = {g}")
    ax.set(
        xlabel="correlation degree F of the generalised coordinates (Eq. 41)",
        ylabel="averaged MAC (Eq. 29)",
        title=title,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, out / fname)


def spearman(x, y) -> float | None:
    """Spearman's rank correlation, or None with fewer than 3 finite points or no spread."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0 or np.ptp(y[keep]) == 0:
        return None
    return float(stats.spearmanr(x[keep], y[keep]).statistic)


def trend_lines(rows: list[dict], states: tuple[str, ...]) -> list[str]:
    """Per state: the rank correlation of MAC with F (the paper: MAC falls as F rises)."""
    lines = []
    for s in states:
        sub = [r for r in rows if r["state"] == s]
        rho = spearman([r["F"] for r in sub], [r["mac_mean"] for r in sub])
        lines.append(f"{s}: Spearman ρ(F, MAC) = {fmt(rho, 2)} over {len(sub)} passes: {describe(rho, 'MAC', 'F')}.")
    return lines


def describe(rho: float | None, y: str, x: str) -> str:
    """Words for a rank correlation: |ρ| < 0.3 is called no clear trend."""
    if rho is None:
        return "too few points"
    if rho <= -0.3:
        return f"{y} falls as {x} rises"
    if rho >= 0.3:
        return f"{y} rises with {x}"
    return "no clear trend"


def state_means(rows: list[dict], states: tuple[str, ...]) -> dict[str, float]:
    return {
        s: float(np.mean([r["mac_mean"] for r in rows if r["state"] == s]))
        for s in states
        if any(r["state"] == s for r in rows)
    }


def mac_f_table(rows: list[dict], axis: str, values, label: str, states: tuple[str, ...]) -> str:
    """Markdown table: one row per value of ``axis``, the averaged MAC and F (Eq. 41) of each state."""
    by = {(r[axis], r["state"]): r for r in rows}
    table = []
    for value in values:
        cells = [value]
        for s in states:
            r = by.get((value, s))
            cells += [fmt(r["mac_mean"]) if r else "-", fmt(r["F"], 3) if r else "-"]
        table.append(cells)
    header = [label] + [f"{q} {s}" for s in states for q in ("MAC", "F")]
    return md_table(header, table)
