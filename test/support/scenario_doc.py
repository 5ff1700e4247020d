"""docs/scenario.md's table of every scenario key, generated from the schema (one source for keys and defaults).

    .venv/bin/python test/support/scenario_doc.py --write   # rewrite the table in docs/scenario.md
"""

from __future__ import annotations

import sys
from pathlib import Path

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
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table() -> str:
    rows = ["| key | default | unit | meaning | accepted |", "|---|---|---|---|---|"]
    for key in SCHEMA:
        rows.append(f"| `{key.path}` | `{key.default!r}` | {key.unit} | {_cell(key.doc)} | "
                    f"{_cell(key.range_text())} |")
    rows += [f"| `{p}` | `{d}` | {u} | {_cell(m)} | {_cell(a)} |" for p, d, u, m, a in SPECIAL]
    return "\n".join(rows)


def block() -> str:
    return f"{BEGIN}\n{table()}\n{END}"


def documented() -> str:
    return generated.documented(DOC, BEGIN, END)


if __name__ == "__main__":
    generated.main(sys.argv, DOC, BEGIN, END, block(), table())
