"""Study `roughness` (paper Sec. 3.2.2, Fig. 12a): nine road profiles, intact against support_fixed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bridge_monitor.studies.base import PROFILES, Study, pass_definition
from bridge_monitor.studies.correlation import mac_f_table, scatter_mac_f, state_means, trend_lines
from bridge_monitor.studies.output import failures_note, ok_rows

STATES = ("intact", "support_fixed")
GRADES = ("EG", "GD", "ST")  # extra good, good, standard (Table 4)


def cases(quick: bool) -> list:
    # The nine noise-free passes are cheap, so --quick keeps all of them (the trend is over profiles).
    return [pass_definition("roughness", s, profile=p) for p in PROFILES for s in STATES]


def analyse(rows: list[dict], out: Path, quick: bool) -> str:
    good = ok_rows(rows)
    text = [
        "Scenario: 10 m/s, 4 monitoring vehicles, 10 t trucks, no noise; the nine named profiles EG1-ST3 "
        "(each a fixed seed of the simulator's road generator).",
        "",
    ]
    text += [mac_f_table(good, "profile", PROFILES, "profile", STATES), ""]
    means = state_means(good, STATES)
    if len(means) == 2:
        verdict = "exceeds" if means["intact"] > means["support_fixed"] else "does NOT exceed"
        text.append(
            f"Mean over the profiles: intact {means['intact']:.4f}, support_fixed {means['support_fixed']:.4f}: "
            f"intact {verdict} support_fixed (the paper: intact is larger in general)."
        )
        text.append("")
    text += [f"- {line}" for line in trend_lines(good, STATES)]
    for s in STATES:
        grade_f = {g: [r["F"] for r in good if r["state"] == s and r["profile"].startswith(g)] for g in GRADES}
        cells = ", ".join(f"{g} {np.median(v):.3f}" for g, v in grade_f.items() if v)
        text.append(f"- {s}: median F per grade (smooth to rough): {cells}.")
    text += [
        "",
        "The paper plots these points without tabulating them. It reports that MAC falls as F rises, more "
        "clearly for damage 1, that intact is above damage 1, and that 'the correlation strengthens as the grade "
        "of roughness increases' while attributing it to rough profiles having lower correlation; the two halves "
        "of that sentence disagree, so we only report our F per grade.",
        "",
    ]
    if good:
        png = scatter_mac_f(good, out, "roughness_fig12a.png", "Fig. 12(a): nine profiles", "state", annotate="profile")
        text.append(f"![roughness]({png})")
    note = failures_note(rows)
    return "\n".join(text + (["", note] if note else []))


STUDY = Study("roughness", "Effect of road roughness (Sec. 3.2.2, Fig. 12a)", cases, analyse)
