"""Study `speed` (paper Sec. 3.2.2, Fig. 12b): convoy speed 5 to 15 m/s, intact against support_fixed."""

from __future__ import annotations

from pathlib import Path

from bridge_monitor.figures import new_figure, save_figure
from bridge_monitor.studies.base import STATE_COLOURS, STATE_LABELS, Study, pass_definition
from bridge_monitor.studies.correlation import describe, mac_f_table, scatter_mac_f, spearman, state_means, trend_lines
from bridge_monitor.studies.output import failures_note, fmt, ok_rows

STATES = ("intact", "support_fixed")
SPEEDS_FULL = tuple(range(5, 16))
SPEEDS_QUICK = (5, 10, 15)


def cases(quick: bool) -> list:
    speeds = SPEEDS_QUICK if quick else SPEEDS_FULL
    return [pass_definition("speed", s, speed=v) for v in speeds for s in STATES]


def _plot_vs_speed(good: list[dict], out: Path) -> str:
    fig = new_figure(10, 4)
    ax_m, ax_f = fig.subplots(1, 2)
    for s in STATES:
        sub = sorted((r for r in good if r["state"] == s), key=lambda r: r["speed"])
        v = [r["speed"] for r in sub]
        ax_m.plot(v, [r["mac_mean"] for r in sub], "o-", color=STATE_COLOURS[s], label=STATE_LABELS[s])
        ax_f.plot(v, [r["F"] for r in sub], "o-", color=STATE_COLOURS[s], label=STATE_LABELS[s])
    ax_m.set(xlabel="speed [m/s]", ylabel="averaged MAC", title="averaged MAC against speed (GD1)")
    ax_f.set(xlabel="speed [m/s]", ylabel="F (Eq. 41)", title="correlation degree against speed")
    for ax in (ax_m, ax_f):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return save_figure(fig, out / "speed_vs_speed.png")


def analyse(rows: list[dict], out: Path, quick: bool) -> str:
    good = ok_rows(rows)
    speeds = SPEEDS_QUICK if quick else SPEEDS_FULL
    text = [
        f"Scenario: GD1, 4 monitoring vehicles, 10 t trucks, no noise; speeds {', '.join(map(str, speeds))} m/s.",
        "",
    ]
    text += [mac_f_table(good, "speed", speeds, "speed [m/s]", STATES), ""]
    means = state_means(good, STATES)
    if len(means) == 2:
        text += [f"Mean over the speeds: intact {means['intact']:.4f}, support_fixed {means['support_fixed']:.4f}.", ""]
    text += [f"- {line}" for line in trend_lines(good, STATES)]
    for s in STATES:
        sub = [r for r in good if r["state"] == s]
        rho = spearman([r["speed"] for r in sub], [r["F"] for r in sub])
        text.append(
            f"- {s}: Spearman ρ(speed, F) = {fmt(rho, 2)}: {describe(rho, 'F', 'the speed')} "
            "(the paper: F rises as the speed falls)."
        )
    text.append("")
    if good:
        text.append(
            f"![speed]({scatter_mac_f(good, out, 'speed_fig12b.png', 'Fig. 12(b): speeds', 'state', annotate='speed')})"
        )
        text.append(f"![speed]({_plot_vs_speed(good, out)})")
    note = failures_note(rows)
    return "\n".join(text + (["", note] if note else []))


STUDY = Study("speed", "Effect of the convoy speed (Sec. 3.2.2, Fig. 12b)", cases, analyse)
