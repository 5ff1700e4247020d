"""The estimator node with a learned baseline file: its threshold judges each pass; a baseline built with
another estimator method is refused at start-up (one line, exit 2)."""

import json
import subprocess

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64

from bridge_monitor.cli import main
from bridge_monitor.estimation import EstimatorConfig, estimate, load_baseline
from bridge_monitor.ros import demo
from bridge_monitor.ros.diagnostics import values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario

pytestmark = pytest.mark.ros

SETS = ["sensors.noise=0.01", "sensors.noise_seed=3000"]


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    path = tmp_path_factory.mktemp("bl") / "b.json"
    assert main(["baseline", "build", "--simulate", "--set", "sensors.noise=0.01", "--passes", "40",
                 "--out", str(path)]) == 0
    return path


def test_node_uses_the_files_threshold(probe, graph, learned):
    base = load_baseline(learned)
    pd = simulate(load_scenario("intact", SETS)).pass_data
    want = estimate(pd, EstimatorConfig(threshold=base.threshold), base)
    macs, diag = [], []
    subs = [probe.create_subscription(Float64, "/bridge_monitor/mac", lambda m: macs.append(m.data),
                                      result_qos(reader=True)),
            probe.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diag.extend(m.status),
                                      diagnostics_qos())]
    est = lambda: [s for s in diag if s.name == "estimator: estimate" and "sequence" in values_of(s)]  # noqa: E731
    try:
        procs = [graph.start("sync"), graph.start("estimator", {"baseline": str(learned), "threshold": 0.2}),
                 graph.start("simulator", {"scenario": "intact", "set": SETS, "rate_factor": 0.0,
                                           "min_subscribers": 1})]
        assert probe.spin_until(lambda: macs and est(), 60, procs[:2]), graph.log_text()
        vals = values_of(est()[0])
        assert abs(macs[0] - want.mac_mean) <= 1e-9
        assert float(vals["threshold"]) == pytest.approx(base.threshold, abs=1e-9)  # not the parameter's 0.2
        assert vals["state"] == want.state and vals["baseline"] == str(learned)
    finally:
        for s in subs:
            probe.destroy_subscription(s)


def test_node_refuses_a_baseline_of_another_method(tmp_path, learned):
    other = tmp_path / "robust.json"
    other.write_text(json.dumps(json.loads(learned.read_text()) | {"method": "robust"}))
    p = subprocess.run(demo.node_command("estimator", {"baseline": str(other)}), capture_output=True, text=True,
                       timeout=90)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "method 'robust'" in lines[0], p.stderr
