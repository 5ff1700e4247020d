"""docs/scenario.md's table of every scenario key, generated from the schema (one source for keys and defaults):
the world's keys, the non-scalar ones, then the estimation section's: its fields in one row (their own table is
docs/estimation.md's) and every declared method's own settings, ``estimation.<method>.<key>``, one row each.

    .venv/bin/python test/support/scenario_doc.py --write   # rewrite the table in docs/scenario.md
"""

from __future__ import annotations

import sys
from pathlib import Path

from bridge_monitor.estimation.config import setting_keys
from bridge_monitor.simulation.scenario import SCHEMA

try:
    from support import generated
except ModuleNotFoundError:  # run as a script: test/support/ itself is on the path
    import generated  # type: ignore[no-redef]

DOC = Path(__file__).resolve().parents[2] / "docs" / "scenario.md"
BEGIN, END = "<!-- keys: begin (test/support/scenario_doc.py --write) -->", "<!-- keys: end -->"
#: The keys that are not scalars, and so not in SCHEMA: their default and meaning in words.
SPECIAL = (
    ("name", "'intact'", "-", "scenario name, carried into reports and bags", "text"),
    ("bridge.damage", "[]", "-", "list of damages (below)", "a list"),
    ("road.profile", "'GD1'", "-", "road roughness (below)", "EG1..ST3, smooth, {alpha, eta, xi, seed}, "
                                                             "{amplitude, wavelength}"),
    ("road.bridges", "[]", "-", "further bridges along the road (docs/vehicles.md, routes)", "a list"),
    ("estimation.<key>", "see docs/estimation.md", "-", "an estimator setting (docs/estimation.md, "
     "'Configuration'); kept only where not default", "as there"),
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table() -> str:
    rows = ["| key | default | unit | meaning | accepted |", "|---|---|---|---|---|"]
    methods = [(f"estimation.{k.path}", k) for k in setting_keys().values()]
    rows += [_row(k.path, k) for k in SCHEMA]
    rows += [f"| `{p}` | `{d}` | {u} | {_cell(m)} | {_cell(a)} |" for p, d, u, m, a in SPECIAL]
    rows += [_row(path, key, f"{path.split('.')[1]} method: ") for path, key in methods]
    return "\n".join(rows)


def _row(path: str, key, prefix: str = "") -> str:
    return f"| `{path}` | `{key.default!r}` | {key.unit} | {_cell(prefix + key.doc)} | {_cell(key.range_text())} |"


SECTION = generated.Section(DOC, BEGIN, END, table)
block, documented = SECTION.block, SECTION.documented

if __name__ == "__main__":
    SECTION.main(sys.argv)
