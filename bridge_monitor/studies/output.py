"""Study outputs: CSV of every case, PNG figures (Agg, fixed pixel size), markdown helpers."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from bridge_monitor.studies.runner import atomic_write_text


def flatten(row: dict) -> dict:
    """Nested dicts -> ``a.b``; lists -> ``a_1, a_2, ...`` (1-based, recursively)."""
    out: dict = {}

    def put(key: str, value) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                put(f"{key}.{k}", v)
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value, start=1):
                put(f"{key}_{i}", v)
        else:
            out[key] = value

    for k, v in row.items():
        put(k, v)
    return out


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(float(value))  # repr round-trips exactly; float(): numpy 2
    return str(value)


def write_csv(path: Path, rows: list[dict]) -> None:
    """One line per row; columns in first-seen order; missing cells empty."""
    flat = [flatten(r) for r in rows]
    columns: dict[str, None] = {}
    for r in flat:
        columns.update(dict.fromkeys(r))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for r in flat:
        writer.writerow([_cell(r.get(c)) for c in columns])
    atomic_write_text(path, buf.getvalue())


def fmt(value, digits: int = 4) -> str:
    """A number for a markdown table; '-' for missing."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


def md_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def ok_rows(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("status") == "ok" and r.get("valid", True)]


def failures_note(rows: list[dict]) -> str:
    """A markdown paragraph listing failed or invalid cases, or '' when there are none."""
    bad = [r for r in rows if r.get("status") != "ok" or not r.get("valid", True)]
    if not bad:
        return ""
    items = [f"- `{r['case']}`: {r.get('reason') or 'invalid'}" for r in bad[:20]]
    more = f"\n- ... and {len(bad) - 20} more (see the CSV)" if len(bad) > 20 else ""
    return (
        f"**{len(bad)} case(s) failed or gave an invalid assessment** (excluded from the figures):\n\n"
        + "\n".join(items)
        + more
    )
