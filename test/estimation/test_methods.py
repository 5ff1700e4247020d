"""The method registry: a method added from a test file alone runs through estimate, the CLI and the node."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from support.plugins import PLUGINS, plugin_env

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import EstimatorConfig, estimate, methods


@pytest.fixture(scope="module")
def toy():
    """The toy distribution installed in this process: its folder on sys.path, the registry rediscovered."""
    sys.path.insert(0, str(PLUGINS))
    methods._REGISTRY.clear()
    yield "toy_unit_norm"
    sys.path.remove(str(PLUGINS))
    methods._REGISTRY.clear()


@pytest.fixture(scope="module")
def clean_pass():
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    return simulate(load_scenario("intact")).pass_data




def test_paper_is_the_default_and_first():
    assert EstimatorConfig().method == "paper"
    assert methods.names()[0] == "paper"


def test_unknown_method_is_refused_naming_the_known_ones():
    with pytest.raises(InputError, match=r"method must be one of paper.*got 'nope'"):
        EstimatorConfig(method="nope")


def test_toy_method_through_estimate(toy, clean_pass):
    paper = estimate(clean_pass)
    a = estimate(clean_pass, EstimatorConfig(method=toy))
    assert a.method == toy and paper.method == "paper"
    # MAC is scale-invariant: same MACs; the shapes differ only by normalisation (unit norm vs max +1)
    assert a.mac == pytest.approx(paper.mac, abs=1e-12)
    for s, p in zip(a.mode_shapes, paper.mode_shapes, strict=True):
        assert np.linalg.norm(s) == pytest.approx(1.0)
        assert max(np.abs(p)) == pytest.approx(1.0)
        assert np.allclose(np.asarray(s) * np.linalg.norm(p), p)


def test_toy_method_through_the_cli(toy, capsys):
    from bridge_monitor.cli import main

    assert main(["assess", "--simulate", "--method", toy, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == toy
    assert np.linalg.norm(doc["mode_shapes"][0]) == pytest.approx(1.0)


def test_toy_method_as_a_plugin_in_a_fresh_process():
    out = subprocess.run([sys.executable, "-m", "bridge_monitor.cli", "assess", "--simulate", "--method",
                          "toy_unit_norm", "--json"], env=plugin_env(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["method"] == "toy_unit_norm"


def test_broken_plugin_is_one_line_error(tmp_path):
    dist = tmp_path / "broken_method-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-method\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[bridge_monitor.methods]\nbroken = no_such_plugin_module:METHOD\n")
    env = plugin_env()
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env["PYTHONPATH"]])
    out = subprocess.run([sys.executable, "-m", "bridge_monitor.cli", "assess", "--simulate", "--json"], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "no_such_plugin_module" in out.stderr


# -- a method's own settings: estimation.<method>.<key> -------------------------------------------------------
def _norms(doc) -> list[float]:
    return [float(np.linalg.norm(s)) for s in doc["mode_shapes"]]


def test_the_toy_setting_reaches_the_method_through_estimate(toy, clean_pass):
    """The toy's one setting, norm: its shapes' Euclidean norm (the MACs stay the paper's, scale-invariant)."""
    a = estimate(clean_pass, EstimatorConfig(method=toy, settings={"toy_unit_norm.norm": 2.5}))
    assert [np.linalg.norm(s) for s in a.mode_shapes] == pytest.approx([2.5] * len(a.mode_shapes))
    assert a.mac == pytest.approx(estimate(clean_pass).mac, abs=1e-12)


def test_the_toy_setting_reaches_the_method_through_the_cli_and_a_scenario(toy, tmp_path):
    from support.cli import run_cli

    code, out, err = run_cli("assess", "--simulate", "--method", toy, "--estimation", "toy_unit_norm.norm=2.5",
                             "--json")
    assert code == 0, err
    assert _norms(json.loads(out)) == pytest.approx([2.5, 2.5, 2.5])
    scenario = tmp_path / "toy.yaml"  # the nested form, typed as people type it
    scenario.write_text("estimation:\n  method: toy_unit_norm\n  toy_unit_norm:\n    norm: 3.0e0\n")
    code, out, err = run_cli("assess", "--simulate", "--scenario", scenario, "--json")
    assert code == 0, err
    assert _norms(json.loads(out)) == pytest.approx([3.0, 3.0, 3.0])


@pytest.mark.parametrize(("argv", "words"), [
    (["--estimation", "toy_unit_norm.nrom=2"], "unknown estimator setting 'toy_unit_norm.nrom' (did you mean "
                                               "'toy_unit_norm.norm'?)"),
    (["--estimation", "toy_unit_norm.norm=0"], "--estimation toy_unit_norm.norm: must be > 0, got 0.0"),
    (["--estimation", "toy_unit_norm.norm=2", "--method", "paper"],
     "estimation config: toy_unit_norm.norm is a setting of method toy_unit_norm, but the method is paper: select "
     "method toy_unit_norm or drop the setting"),
    (["--estimation", "robust.band_low_hz=70", "--method", "robust"],
     "estimation config: robust.band_low_hz must be < robust.band_high_hz, got 70.0 and 60.0"),
])
def test_a_bad_method_setting_is_one_line_naming_it(toy, argv, words):
    from support.cli import run_cli

    code, _, err = run_cli("assess", "--simulate", *argv)
    assert code == 2 and err.count("\n") == 1 and words in err, err


def test_robust_settings_reach_the_robust_estimator(clean_pass):
    """robust.* build the RobustEstimator's levers: at their defaults RobustConfig() (so the method's results
    are unchanged); with the band-pass off and the pointwise conversion it is the paper's Eqs. 5-7, 21 on the
    same samples, so the paper's MAC to rounding."""
    from bridge_monitor.estimation.robust.method import RobustConfig

    robust = EstimatorConfig(method="robust")
    assert methods.create(robust).robust == RobustConfig()
    off = EstimatorConfig.from_mapping({"method": "robust", "robust": {"bandpass": False, "conversion": "pointwise"}})
    est = methods.create(off)
    assert est.robust == RobustConfig(band_hz=None, conversion="pointwise")
    np.testing.assert_allclose(est.run(clean_pass).mac, estimate(clean_pass).mac, atol=1e-9)
    band = methods.create(robust.with_settings({"robust.band_low_hz": 1, "robust.band_high_hz": 40.0}))
    assert band.robust.band_hz == (1.0, 40.0) and band.robust.smoothing == RobustConfig().smoothing


def test_frequency_stages_choose_robust_or_field_steps():
    """frequency.stages: robust (the default) gives robust's Assessment, field gives field's (each vehicle's tire
    scale estimated first); either carries the frequency verdict. With a 1 % wheel error on vehicle 2 the two
    stages differ, and field's f1 is the error-free pass's to 0.05 Hz (its scale estimate undoes the error)."""
    import dataclasses

    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    sc = load_scenario("intact", ["sensors.odometry.wheel_circumference_error=0.01"])
    pd = simulate(sc).pass_data
    clean = simulate(load_scenario("intact")).pass_data
    base = EstimatorConfig(method="frequency")
    default, field = methods.create(base), methods.create(base.with_settings({"frequency.stages": "field"}))
    robust_a = methods.create(dataclasses.replace(base, method="robust")).run(pd)
    field_a = methods.create(dataclasses.replace(base, method="field")).run(pd)
    a, b = default.run(pd), field.run(pd)
    assert a.mac == robust_a.mac and a.frequencies_hz == robust_a.frequencies_hz and a.frequency is not None
    assert b.mac == field_a.mac and b.frequencies_hz == field_a.frequencies_hz and b.frequency is not None
    assert a.mac != b.mac
    f_clean = methods.create(base.with_settings({"frequency.stages": "field"})).run(clean).frequencies_hz[0]
    assert abs(b.frequencies_hz[0] - f_clean) < 0.05
    with pytest.raises(InputError, match=r"frequency\.stages"):
        base.with_settings({"frequency.stages": "paper"})
