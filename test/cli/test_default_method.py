"""The default method follows the sensors (README, "Which method"): the paper's sensors keep ``paper`` (its
figures and golden bags do not change), real sensors select ``robust``, uncalibrated tire counts ``field``."""

import ast
import json
from pathlib import Path

import pytest
import yaml
from support.cli import run_cli

from bridge_monitor.simulation.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("name", "overrides", "method"), [
    ("intact", [], "paper"), ("support_fixed", [], "paper"), ("stiffness_loss", [], "paper"),
    ("intact", ["sensors.noise=0.03"], "paper"),  # the paper's relative noise (Sec. 3.2.3) is the paper's world
    ("realistic", [], "robust"), ("realistic_support_fixed", [], "robust"),  # datasheet sensors, 2e-4 wheels
    ("intact", ["sensors.laser.noise=2e-5"], "robust"), ("intact", ["sensors.timing.imu.rate=500"], "robust"),
    ("intact", ["sensors.odometry.wheel_circumference_error=5e-4"], "robust"),  # robust holds it (docs/vehicles.md)
    ("intact", ["sensors.odometry.wheel_circumference_error=2e-3"], "field"),  # robust does not
    ("field", [], "field"), ("field_support_fixed", [], "field"),
])
def test_the_method_for_a_scenarios_sensors(name, overrides, method):
    assert load_scenario(name, overrides).method_for_sensors()[0] == method


def _assessed_method(capsys, *argv) -> str:
    code, out, _ = run_cli("assess", "--simulate", *argv, "--json")
    assert code in (0, 2)
    return json.loads(out)["method"]


def test_assess_simulate_selects_it_unless_someone_chose(capsys):
    real = ["--scenario", "realistic", "--set", "convoy.speed_variation.amplitude=0"]
    assert _assessed_method(capsys, *real) == "robust"
    assert _assessed_method(capsys, *real, "--method", "paper") == "paper"  # the flag wins
    assert _assessed_method(capsys, *real, "--set", "estimation.method=field") == "field"  # so does the scenario's
    # (a scenario's estimation.method equal to the default, paper, is dropped with the other defaults: --method)
    assert _assessed_method(capsys) == "paper"  # the paper's scenario


def test_shipped_configs_follow_the_rule():
    """The simulated graph (bridge_monitor.launch.py: the simulator's paper scenario) gets estimation.yaml's
    paper; the vehicle kit (van_example.yaml, real sensors) robust."""
    shared = yaml.safe_load((ROOT / "config" / "estimation.yaml").read_text())["/**"]["ros__parameters"]
    tree = ast.parse((ROOT / "launch" / "bridge_monitor.launch.py").read_text())
    default = next(ast.literal_eval(c.keywords[0].value) for c in ast.walk(tree) if isinstance(c, ast.Call)
                   and getattr(c.func, "id", None) == "DeclareLaunchArgument" and ast.literal_eval(c.args[0]) ==
                   "scenario")
    assert shared["method"] == load_scenario(default).method_for_sensors()[0] == "paper"
    van = yaml.safe_load((ROOT / "config" / "van_example.yaml").read_text())
    assert van["/**/sync"]["ros__parameters"]["method"] == van["/**/estimator"]["ros__parameters"]["method"] == \
        load_scenario("realistic").method_for_sensors()[0] == "robust"
