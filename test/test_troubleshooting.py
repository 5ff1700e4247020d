"""docs/troubleshooting.md maps every /diagnostics key the nodes publish and every reason template the code gives
for a refusal to its cause and fix: both are read from the source (test/support/reasons.py), not from a list."""

from __future__ import annotations

import re
from pathlib import Path

from support import reasons

DOC = Path(__file__).resolve().parents[1] / "docs" / "troubleshooting.md"


def _doc() -> str:
    return DOC.read_text().replace("\\|", "|")


def _spans(text: str) -> set[str]:
    return set(re.findall(r"`([^`]+)`", text))


def test_every_diagnostic_key_is_explained():
    spans = _spans(_doc())
    documented = {k.replace("<k>", "…").replace("<i>", "…") for s in spans for k in re.split(r"[,/] *", s)}
    missing = {node: [k for k in keys if k not in documented] for node, keys in reasons.diagnostic_keys().items()}
    missing = {k: v for k, v in missing.items() if v}
    assert not missing, f"docs/troubleshooting.md lacks diagnostic keys: {missing}"


def test_every_refusal_reason_is_explained():
    spans = _spans(_doc())
    missing = {m: [t for t in found if t not in spans] for m, found in reasons.reason_templates().items()}
    missing = {k: v for k, v in missing.items() if v}
    assert not missing, f"docs/troubleshooting.md lacks reasons: {missing}"


def test_the_reader_finds_what_it_should():
    """The extraction itself: known keys and templates of each kind of source are found (a reader that finds
    nothing would pass the tests above)."""
    keys = reasons.diagnostic_keys()
    assert {"lost", "flood", "passes_dropped", "reason"} <= set(keys["sync_node.py"])  # counters, _pass_values
    assert {"mac_mean", "clock_offset_vehicle_…_s", "mac_mode_…"} <= set(keys["estimator_node.py"])
    found = reasons.reason_templates()
    assert "duplicate stamp t=… s on …" in found["sync/faults.py"]  # Found(counter, text)
    assert "fell silent (no message for … s after t=… s)" in found["sync/faults.py"]  # returned by unfinished()
    assert "need at least 3 vehicles, got …" in found["estimation/stages.py"]  # raise Unassessable(...)
    assert "in use by another writer" in found["history/store.py"]  # raised errors
    assert sum(map(len, found.values())) > 100
