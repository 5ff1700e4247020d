"""The MAC trend per bridge: one panel per bridge, MAC per pass over time, the threshold and the alarm band."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bridge_monitor.figures import new_figure, save_figure
from bridge_monitor.records.record import stamp_text

_COLOURS = {"consistent": "tab:green", "deviates": "tab:red", "undetermined": "tab:orange",
            "invalid": "tab:grey"}  # undetermined: outside its baseline's conditions, or one pass not judged
_ALARM_COLOURS = {"consistent": "tab:green", "deviates": "tab:red", "undetermined": "lightgrey"}


def _spans(times, states, state: str) -> list[tuple[float, float]]:
    """(first, last) times of each run of records after which the alarm state was ``state``."""
    out: list[tuple[float, float]] = []
    start: float | None = None
    prev = 0.0  # the previous record's time (set before a run can end)
    for t, s in zip(times, states, strict=True):
        if s == state and start is None:
            start = t
        elif s != state and start is not None:
            out.append((start, prev))
            start = None
        prev = t
    if start is not None:
        out.append((start, prev))
    return out


def _axis(records) -> tuple[np.ndarray, str]:
    """Seconds since the first pass, or the pass's place in the store when passes share stamps (simulated
    passes each start at stamp 0)."""
    t0 = records[0].exit_ns
    times = np.array([(r.exit_ns - t0) / 1e9 for r in records])
    if len(times) > 1 and not np.all(np.diff(times) > 0):
        return np.arange(1.0, len(records) + 1), "record (passes share stamps)"
    return times, "time since the first pass [s]"


def _panel(ax, bridge: str, records, states) -> None:
    times, xlabel = _axis(records)
    for state, colour in _COLOURS.items():
        sel = [i for i, r in enumerate(records) if r.state == state and r.valid]
        if sel:
            ax.plot(times[sel], [records[i].mac_mean for i in sel], "o", color=colour, label=f"pass: {state}")
    invalid = [i for i, r in enumerate(records) if not r.valid]
    if invalid:
        ax.plot(times[invalid], np.ones(len(invalid)), "x", color=_COLOURS["invalid"], label="invalid pass (at 1)")
    thresholds = [r.threshold for r in records]
    ax.step(times, thresholds, where="post", color="k", linestyle="--", label="threshold")
    low = min([r.mac_mean for r in records if r.valid] + thresholds) - 0.01
    ax.fill_between(times, low, thresholds, step="post", color="tab:red", alpha=0.08, label="single-pass alarm band")
    half = 0.5 * (float(np.min(np.diff(times))) if len(times) > 1 else 1.0)
    for state, colour in _ALARM_COLOURS.items():  # the multi-pass alarm state as a strip along the top
        for k, (a, b) in enumerate(_spans(list(times), states, state)):
            ax.axvspan(a - half, b + half, ymin=0.94, ymax=1.0, color=colour, alpha=0.6,
                       label=None if k else f"alarm: {state}")
    ax.set_ylim(low, 1.0 + 0.08 * (1.0 - low))
    first = stamp_text(records[0].exit_ns)
    ax.set_title(f"bridge {bridge}: {len(records)} passes, alarm {states[-1]} (first pass {first})")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("averaged MAC")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize="small")


def plot_trend(by_bridge: dict, path) -> str:
    """PNG of ``{bridge: (records, alarm states)}``, one panel per bridge; returns the file name."""
    fig = new_figure(12.6, 3.2 * len(by_bridge) + 0.4)
    axes = fig.subplots(len(by_bridge), 1, squeeze=False)[:, 0]
    for ax, (bridge, (records, states)) in zip(axes, sorted(by_bridge.items()), strict=True):
        _panel(ax, bridge, records, states)
    return save_figure(fig, Path(path))
