"""Study `mass` (paper Sec. 3.2.2, Fig. 12c): two heavy-truck masses, intact against support_fixed.

The paper does not give the second mass; we use 10 t (Table 2) and 20 t, each over several profiles
so that the F axis has a spread.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bridge_monitor.studies.base import PROFILES, Study, pass_definition
from bridge_monitor.studies.correlation import scatter_mac_f, trend_lines
from bridge_monitor.studies.output import failures_note, fmt, md_table, ok_rows

STATES = ("intact", "support_fixed")
MASSES = (10000, 20000)
PROFILES_QUICK = ("EG1", "GD1", "ST1")


def _profiles(quick: bool) -> tuple[str, ...]:
    return PROFILES_QUICK if quick else PROFILES


def cases(quick: bool) -> list:
    return [
        pass_definition("mass", s, profile=p, truck_mass=m) for m in MASSES for p in _profiles(quick) for s in STATES
    ]


def analyse(rows: list[dict], out: Path, quick: bool) -> str:
    good = ok_rows(rows)
    text = [
        f"Scenario: 10 m/s, 4 monitoring vehicles, no noise; truck mass {MASSES[0] / 1000:g} t (Table 2) and "
        f"{MASSES[1] / 1000:g} t (our choice: the paper gives no value), profiles {', '.join(_profiles(quick))}.",
        "",
    ]
    table = []
    for m in MASSES:
        for s in STATES:
            sub = [r for r in good if r["truck_mass"] == m and r["state"] == s]
            if sub:
                table.append(
                    [
                        f"{m / 1000:g} t",
                        s,
                        len(sub),
                        fmt(float(np.mean([r["mac_mean"] for r in sub]))),
                        fmt(float(np.median([r["F"] for r in sub])), 3),
                    ]
                )
    text += [md_table(["truck mass", "state", "passes", "mean MAC", "median F"], table), ""]
    text += [f"- {line}" for line in trend_lines(good, STATES)]
    for s in STATES:
        pairs = paired_f(good, s)
        if pairs:
            higher = sum(heavy > light for light, heavy in pairs)
            text.append(
                f"- {s}: F is higher with the heavier trucks on {higher} of {len(pairs)} profiles "
                "(the paper: F increases with the truck weight)."
            )
    text.append("")
    if good:
        text.append(f"![mass]({scatter_mac_f(good, out, 'mass_fig12c.png', 'Fig. 12(c): truck masses', 'truck_mass')})")
    note = failures_note(rows)
    return "\n".join(text + (["", note] if note else []))


def paired_f(rows: list[dict], state: str) -> list[tuple[float, float]]:
    """(F light, F heavy) per profile that has both masses, for one state."""
    f = {(r["profile"], r["truck_mass"]): r["F"] for r in rows if r["state"] == state}
    return [(f[p, MASSES[0]], f[p, MASSES[1]]) for p in PROFILES if (p, MASSES[0]) in f and (p, MASSES[1]) in f]


STUDY = Study("mass", "Effect of the truck mass (Sec. 3.2.2, Fig. 12c)", cases, analyse)
