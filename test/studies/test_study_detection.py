"""Study `detection`: the ROC/AUC/power helpers against analytic values, and the quick study end to end."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from scipy import stats

from bridge_monitor.studies import detection, power, run_study


def test_auc_of_two_normals_matches_the_binormal_formula():
    # MAC_intact ~ N(0.9, s), MAC_damaged ~ N(0.9 - d, s): AUC = Phi(d / (s sqrt 2))
    rng = np.random.default_rng(1)
    s, d = 0.02, 0.02
    intact, damaged = rng.normal(0.9, s, 4000), rng.normal(0.9 - d, s, 4000)
    assert detection.auc(intact, damaged) == pytest.approx(stats.norm.cdf(d / (s * np.sqrt(2))), abs=0.01)
    assert detection.auc(intact, intact.copy()) == pytest.approx(0.5)  # ties count half
    assert detection.auc(np.ones(5), np.zeros(5)) == 1.0 and detection.auc(np.zeros(5), np.ones(5)) == 0.0


def test_roc_curve_ends_and_trapezoid_area_equal_auc():
    rng = np.random.default_rng(2)
    neg, pos = rng.normal(0.9, 0.02, 300), rng.normal(0.88, 0.02, 300)
    fa, det = detection.roc_curve(neg, pos)
    assert (fa[0], det[0], fa[-1], det[-1]) == (0.0, 0.0, 1.0, 1.0)
    assert np.all(np.diff(fa) >= 0) and np.all(np.diff(det) >= 0)
    assert np.trapezoid(det, fa) == pytest.approx(detection.auc(neg, pos), abs=1e-9)


def test_passes_needed_is_the_t_test_sample_size_and_says_inverted():
    rng = np.random.default_rng(3)
    intact, damaged = rng.normal(0.9, 0.02, 200), rng.normal(0.89, 0.02, 200)
    delta = intact.mean() - damaged.mean()
    sigma = np.sqrt(0.5 * (intact.var(ddof=1) + damaged.var(ddof=1)))
    assert detection.passes_needed(intact, damaged) == power.samples_per_group(delta, sigma)
    assert detection.passes_needed(damaged, intact) == "inverted"


def test_grades_scale_the_datasheet_noise_and_keep_the_count_step():
    from bridge_monitor.simulation.scenario import load_scenario

    real = load_scenario("realistic")
    three = dict(o.split("=", 1) for o in detection.grade_overrides("3x"))
    assert float(three["sensors.laser.noise"]) == pytest.approx(3 * real["sensors.laser.noise"])
    assert float(three["sensors.accelerometer.noise_density"]) == pytest.approx(
        3 * real["sensors.accelerometer.noise_density"])
    assert float(three["sensors.odometry_resolution"]) == real["sensors.odometry_resolution"]
    assert detection.grade_overrides("ideal") == []
    for g in detection.GEOMETRIES:  # every geometry fits its road
        load_scenario("intact", overrides=g.overrides())


def test_world_rows_run_the_field_scenarios_for_every_method_after_the_grid():
    from bridge_monitor.estimation import methods
    from bridge_monitor.simulation.scenario import load_scenario

    world = {g for g, *_ in detection.world_rows()}
    full, quick = detection.cases(quick=False), detection.cases(quick=True)
    assert not [c for c in quick if c.labels["geometry"] in world]  # --quick: the grid only, as before
    is_world = [c.labels["geometry"] in world for c in full]
    first = is_world.index(True)
    assert all(is_world[first:]) and not any(is_world[:first])  # the grid's cases (CSV rows) come first
    for geometry in world:
        mine = [c for c in full if c.labels["geometry"] == geometry]
        assert {c.labels["method"] for c in mine} == set(methods.names())
        assert {c.labels["state"] for c in mine} == set(detection.STATES)
    # the field row's passes are the shipped scenarios, key for key
    field = {c.labels["state"]: c.params for c in full if c.labels["geometry"] == detection.FIELD_GEOMETRY}

    def tree(params):
        out = load_scenario(params["scenario"], params["overrides"]).to_dict()
        out.pop("name")
        return out

    for state, shipped in (("intact", "field"), ("support_fixed", "field_support_fixed")):
        expect = load_scenario(shipped).to_dict()
        expect.pop("name")
        assert tree(field[state]) == expect
    sl, intact = tree(field["stiffness_loss"]), tree(field["intact"])
    assert sl["bridge"].pop("damage") and intact["bridge"].pop("damage") == []
    assert sl == intact  # the field world on the stiffness_loss bridge
    lateral = next(c.params for c in full if c.labels["geometry"] == detection.LATERAL_GEOMETRY)
    sc = load_scenario(lateral["scenario"], lateral["overrides"])
    assert sc["convoy.monitoring.lateral.offset"] == 0.01 and sc["road.surface.coherence"] == "isotropic"
    assert sc["sensors.laser.noise"] == load_scenario("realistic")["sensors.laser.noise"]


def test_the_methods_cases_of_one_pass_share_a_task_and_nothing_else_does():
    quick = detection.cases(quick=True)
    groups: dict[str, list] = {}
    for c in quick:
        groups.setdefault(c.share, []).append(c)
    assert len(groups) == len(quick) // len(detection.available_methods()) == 16
    for members in groups.values():
        assert [c.labels["method"] for c in members] == list(detection.available_methods())
        assert len({json.dumps({**c.params, "method": ""}, sort_keys=True) for c in members}) == 1
        assert len({c.key("t") for c in members}) == len(members)  # each case keeps its own cache entry


def test_a_detection_case_gives_the_same_rows_alone_and_sharing_its_pass_with_the_other_methods():
    """10x datasheet noise: most vehicles' counts need the set-membership LP fit; paper and robust fit the same
    counts, so the robust case takes the simulation and the paper case's fits from the memo."""
    from bridge_monitor import memo
    from bridge_monitor.studies.cases import detection_case

    params = [{**c.params, "count": 1} for c in detection.cases(quick=True)
              if (c.labels["grade"], c.labels["role"]) == ("10x", "intact")]
    alone = [json.dumps(detection_case(**p)) for p in params]
    with memo.sharing() as counts:
        first = json.dumps(detection_case(**params[0]))
        assert counts.hits == 0
        shared = [first] + [json.dumps(detection_case(**p)) for p in params[1:]]
    assert [p["method"] for p in params][:2] == ["paper", "robust"]
    assert counts.hits >= 1 + 4  # the simulation and the paper case's four position fits, at least
    assert shared == alone


@pytest.mark.slow
def test_quick_detection_study_end_to_end(tmp_path):
    assert run_study("detection", quick=True, out=tmp_path) == 0
    rows = list(csv.DictReader(open(tmp_path / "detection.csv")))
    methods = detection.available_methods()
    per_method = {m: [r for r in rows if r["method"] == m] for m in methods}
    assert all(per_method.values())
    report = (tmp_path / "detection_report.md").read_text()
    assert "| paper | paper (4 x 1 m, 10 m/s) | ideal |" in report
    for png in ("detection_roc.png", "detection_map.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    # ideal sensors: each state is deterministic, and a seized support changes the shapes (exact MAC 0.94)
    ev = detection.evaluate([{**r, "status": "ok", "valid": r["valid"] == "True",
                              "mode_shapes": _shapes(r), "positions_m": _positions(r),
                              "mac_mean": float(r["mac_mean"]), "seed": int(r["seed"]),
                              "bridge_length": float(r["bridge_length"]),
                              "condition_max": float(r["condition_max"])}
                             for r in per_method["paper"] if r["grade"] == "ideal"
                             and r["geometry"] == detection.PAPER.name])
    assert ev["support_fixed"]["auc"] == 1.0 and ev["false_alarm"] == 0.0


def _shapes(row: dict) -> list[list[float]]:
    keys = sorted((k for k in row if k.startswith("mode_shapes_")), key=lambda k: tuple(map(int, k.split("_")[2:])))
    n_modes = max(int(k.split("_")[2]) for k in keys)
    return [[float(row[k]) for k in keys if int(k.split("_")[2]) == m] for m in range(1, n_modes + 1)]


def _positions(row: dict) -> list[float]:
    keys = sorted((k for k in row if k.startswith("positions_m_")), key=lambda k: int(k.split("_")[-1]))
    return [float(row[k]) for k in keys]


@pytest.mark.slow
def test_design_ranks_convoys_and_prefers_separable_ones(tmp_path, capsys):
    """Datasheet sensors at a constant speed: at 1 m and 3 m spacing the robust method separates a seized
    support (AUC near 1, docs/robust.md); the paper method at 1 m does not (AUC near 0.5)."""
    import json

    from bridge_monitor.cli import main

    common = ["design", "--scenario", "realistic", "--set", "convoy.speed_variation.amplitude=0", "--quick",
              "--cache", str(tmp_path), "--json", "--jobs", "2"]
    assert main(common + ["--spacings", "1,3"]) == 0
    doc = json.loads(capsys.readouterr().out)
    cands = doc["candidates"]
    assert [c["spacing_m"] for c in cands] and {c["spacing_m"] for c in cands} == {1.0, 3.0}
    assert all(c["usable"] and c["auc"] > 0.9 for c in cands)
    keys = [(-c["detection"], c["passes_needed"]) for c in cands]
    assert keys == sorted(keys)  # best first
    assert main(common + ["--method", "paper", "--spacings", "1"]) == 0
    paper = json.loads(capsys.readouterr().out)["candidates"][0]
    assert paper["auc"] < 0.8


def test_design_refuses_bad_bounds_in_one_line(capsys):
    from bridge_monitor.cli import main

    assert main(["design", "--vehicles", "four"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--vehicles" in err
