"""Study `field`: the effects table is valid scenario input, and the quick study runs end to end."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from bridge_monitor.estimation import methods
from bridge_monitor.simulation import varies_per_pass
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.simulation.sensors import SensorModel
from bridge_monitor.studies import STUDIES, field, run_study
from bridge_monitor.studies.detection import PAPER


def test_every_effect_level_is_a_valid_scenario_that_changes_the_world():
    assert "field" in STUDIES
    for effect, levels in field.EFFECTS.items():
        for level, over in levels.items():
            sc = load_scenario("intact", [*PAPER.overrides(), *over])
            drawn = varies_per_pass(sc) or SensorModel.from_scenario(sc).active
            assert drawn or effect in ("none", "tire footprint", "quarter car"), (effect, level)  # no draws
            assert (sc.to_dict() != load_scenario("intact", PAPER.overrides()).to_dict()) == (effect != "none")
    for effect, levels in field.QUICK_EFFECTS.items():
        assert set(levels) <= set(field.EFFECTS[effect])


@pytest.mark.slow  # the whole quick field study
def test_quick_field_study_end_to_end(tmp_path):
    assert run_study("field", quick=True, jobs=2, out=tmp_path) == 0
    with open(tmp_path / "field.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["method"] for r in rows} == set(methods.names())  # every discovered method
    assert all(r["status"] == "ok" for r in rows)
    # the speed-spread passes are different passes, in the band; the ideal world's are one pass
    speeds = {float(r["speed"]) for r in rows if r["effect"] == "speed spread"}
    n_train, n_test = field.PASSES[True]
    assert len(speeds) == n_train + 2 * n_test
    assert all(9.0 <= v <= 11.0 for v in speeds)
    assert {float(r["speed"]) for r in rows if r["effect"] == "none"} == {10.0}
    report = (tmp_path / "field_report.md").read_text()
    for effect, levels in field.QUICK_EFFECTS.items():
        png = tmp_path / f"field_{effect.replace(' ', '_')}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({png.name})" in report
        for level in levels:
            for m in methods.names():
                assert f"| {effect} | {level} | {m} |" in report
    # the ideal world is deterministic: support_fixed detected, no false alarm (the paper's own claim)
    line = next(t for t in report.splitlines() if t.startswith("| none | ideal world | paper |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert float(cells[5]) == 1.0 and float(cells[8]) == 0.0
    spectra = [r for r in rows if r.get("spectrum_signal_1")]
    assert spectra and all(np.isfinite(float(r["spectrum_signal_1"])) for r in spectra)


def test_a_field_case_gives_each_method_the_rows_it_gives_alone_and_aligns_once_for_robust_and_frequency(
        monkeypatch):
    """Every method of one pass in one case shares the position fits and robust's road-profile alignment
    (``memo.sharing``); each method's rows equal those of the method run alone."""
    import json

    from bridge_monitor.estimation.robust import method as robust_method
    from bridge_monitor.studies.cases import field_case

    case = next(c for c in field.cases(quick=True) if c.params["count"] > 1)  # passes drawn per seed
    params = {**case.params, "count": 1, "spectra": 0}
    names = methods.names()
    alone = {m: json.dumps(field_case(**params, only=[m])) for m in names}
    calls = []

    def counted(*args, **kw):
        calls.append(1)
        return align(*args, **kw)

    align = robust_method.align_convoy
    monkeypatch.setattr(robust_method, "align_convoy", counted)
    together = field_case(**params)
    assert {m: json.dumps([r for r in together if r["method"] == m]) for m in names} == alone
    assert {"robust", "frequency"} <= set(names) and len(calls) == 1  # frequency is robust's stages
