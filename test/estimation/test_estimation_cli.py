"""Every estimator setting on the command line: --estimation KEY=VALUE, --estimation-file, a scenario's
estimation: section, and the one-line errors for a mistake."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from support.cli import run_cli

from bridge_monitor.estimation import EstimatorConfig, estimate

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def clean_pass():
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    return simulate(load_scenario("intact")).pass_data


def _mac(*argv) -> float:
    code, out, err = run_cli("assess", "--simulate", "--json", *argv)
    assert code == 0, err
    return json.loads(out)["mac_mean"]


def test_estimation_flag_sets_any_field(clean_pass):
    want = estimate(clean_pass, EstimatorConfig(knot_spacing_s=0.2, integration_margin_m=1.5)).mac_mean
    assert want != estimate(clean_pass).mac_mean  # the settings matter for this pass
    assert _mac("--estimation", "knot_spacing_s=.2", "--estimation", "estimation.integration_margin_m=1.5") == want
    # the scenario's section (--set) gives the same, and --estimation wins over it
    assert _mac("--set", "estimation.knot_spacing_s=0.2", "--set", "estimation.integration_margin_m=1.5") == want
    assert _mac("--set", "estimation.knot_spacing_s=0.3", "--estimation", "knot_spacing_s=0.2",
                "--estimation", "integration_margin_m=1.5") == want


def test_estimation_file_forms(tmp_path, clean_pass):
    want = estimate(clean_pass, EstimatorConfig(knot_spacing_s=0.2)).mac_mean
    section = tmp_path / "est.yaml"
    section.write_text("estimation:\n  knot_spacing_s: 0.2\n")
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("convoy:\n  speed: 10\nestimation:\n  knot_spacing_s: 0.2\n")
    ros = tmp_path / "ros.yaml"  # the nodes' shared block, one value changed
    shipped = (ROOT / "config" / "estimation.yaml").read_text()
    ros.write_text(shipped.replace("knot_spacing_s: 0.1 ", "knot_spacing_s: 0.2 "))
    for f in (section, scenario, ros):
        assert _mac("--estimation-file", str(f)) == want, f.name
    # the shipped block is the defaults
    assert _mac("--estimation-file", str(ROOT / "config" / "estimation.yaml")) == estimate(clean_pass).mac_mean


@pytest.mark.parametrize(("argv", "words"), [
    (["--estimation", "knot_spacing_s", "0.2"], "--estimation 'knot_spacing_s': expected KEY=VALUE"),
    (["--estimation", "convoy.speed=12"], "unknown estimator setting 'convoy.speed' (scenario keys go to --set)"),
    (["--estimation", "knot_spacing=0.2"], "(did you mean 'knot_spacing_s'?)"),
    (["--estimation", "dummy_ends=yes"], "--estimation dummy_ends: expected true or false, got 'yes'"),
    (["--estimation", "threshold=3.0e10"], "--estimation threshold: must be <= 1, got 30000000000.0"),
    (["--estimation", "laser_min_range=6"], "estimation config: laser_min_range must satisfy"),
    (["--method", "robust", "--estimation", "method=paper"], "--method robust and --estimation method=paper"),
    (["--estimation-file", "/nonexistent.yaml"], "cannot read --estimation-file /nonexistent.yaml: no such file"),
])
def test_mistakes_are_one_line(argv, words):
    code, out, err = run_cli("assess", "--simulate", *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], err


def test_estimation_file_without_a_section(tmp_path):
    f = tmp_path / "x.yaml"
    f.write_text("convoy:\n  speed: 12\n")
    code, _, err = run_cli("assess", "--simulate", "--estimation-file", str(f))
    assert code == 2 and "no 'estimation:' section" in err and len(err.strip().splitlines()) == 1
    f.write_text("estimation:\n  treshold: 0.9\n")
    code, _, err = run_cli("assess", "--simulate", "--estimation-file", str(f))
    assert code == 2 and "estimation: unknown estimator setting 'treshold' (did you mean 'threshold'?)" in err


def test_baseline_build_records_the_settings(tmp_path):
    out = tmp_path / "b.json"
    code, _, err = run_cli("baseline", "build", "--simulate", "--passes", "8", "--false-alarm", "0.4",
                        "--set", "sensors.noise=0.01", "--estimation", "knot_spacing_s=0.2", "--out", str(out))
    assert code == 0, err
    info = json.loads(out.read_text())
    assert info["estimator_config"]["knot_spacing_s"] == 0.2 and info["estimator_config"]["pairing"] == "index"
    assert info["estimator_config"]["settings"] == {}  # a method's own settings by name, only those set
    code, _, err = run_cli("baseline", "build", "--simulate", "--passes", "3", "--estimation", "threshold=0.9",
                        "--out", str(out))
    assert code == 2 and "learns the threshold" in err


def test_help_lists_the_flags():
    code, out, _ = run_cli("assess", "--help")
    assert code == 0 and "--estimation KEY=VALUE" in out and "--estimation-file" in out and "knot_spacing_s" in out


def test_bag_passes_are_cut_for_the_given_settings():
    """assess BAG: the passes are assembled as a sync node given the same settings would cut them, so a
    crop of 2 m and the set-membership fit (whose exit tail the default settings leave out) give the full
    simulated record's result (to the bag's own 1e-11, as the golden MACs), not the default cut's."""
    from bridge_monitor.rosbag_io import open_bag, read_bag_passes
    from bridge_monitor.rosbag_io.writer import KEY_SCENARIO
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario, yaml_load

    bag = ROOT / "bags" / "intact"
    full = simulate(load_scenario(yaml_load(open_bag(bag).custom[KEY_SCENARIO], "bag"))).pass_data
    config = EstimatorConfig(integration_margin_m=2.0, knot_spacing_s=0.2, position_method="feasible")
    code, out, err = run_cli("assess", str(bag), "--json", "--estimation", "integration_margin_m=2",
                          "--estimation", "knot_spacing_s=0.2", "--estimation", "position_method=feasible")
    assert code == 0, err
    want = estimate(full, config).mac_mean
    assert abs(json.loads(out)["mac_mean"] - want) <= 1e-10
    default_cut = read_bag_passes(bag).passes[0]
    assert abs(estimate(default_cut, config).mac_mean - want) > 1e-7  # what the bag gave before


def test_fleet_spec_carries_the_settings():
    """assess --jobs: the workers' estimators get the settings, and the resume key names them (only when given,
    so the keys of earlier runs stay valid)."""
    from bridge_monitor.assessing import fleet

    bridges = (fleet.BridgeSetup(None, None, 0.985),)
    plain = fleet.FleetSpec("paper", bridges)
    given = fleet.FleetSpec("paper", bridges, estimation=(("knot_spacing_s", 0.2),))
    assert plain.settings_key() != given.settings_key()
    assert plain.settings_key() == fleet.FleetSpec("paper", bridges, estimation=()).settings_key()
    (estimator,) = fleet.assessor(given).estimators.values()
    assert estimator.config == EstimatorConfig(knot_spacing_s=0.2)
