"""A method registered by a plugin module (test file only) runs in the estimator node over real DDS."""

from __future__ import annotations

import numpy as np
import pytest
from std_msgs.msg import Float64, Float64MultiArray
from support.rosproc import start

from bridge_monitor.msgs import pass_message
from bridge_monitor.ros import demo
from bridge_monitor.ros.qos import pass_qos, result_qos

pytestmark = pytest.mark.ros


def test_plugin_method_in_the_estimator_node(probe, tmp_path, offline):
    """The toy method and its one setting, given as a namespaced parameter in a parameters file's nested map
    (toy_unit_norm: {norm: 2.0}): the published shapes have that norm, the MAC is the paper's."""
    from support.plugins import plugin_env

    pd, paper = offline("intact")
    macs, shapes = [], []
    subs = [
        probe.create_subscription(Float64, "/bridge_monitor/mac", lambda m: macs.append(m.data),
                                  result_qos(reader=True)),
        probe.create_subscription(Float64MultiArray, "/bridge_monitor/mode_shapes", shapes.append,
                                  result_qos(reader=True)),
    ]
    pub = probe.create_publisher(Float64MultiArray, pass_message.TOPIC, pass_qos())
    log = tmp_path / "estimator.log"
    params = tmp_path / "toy.yaml"
    params.write_text("/**:\n  ros__parameters:\n    method: toy_unit_norm\n    toy_unit_norm:\n      norm: 2.0\n")
    proc = start(demo.node_command("estimator", params_file=params), log, env=plugin_env())
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 30, [proc]), log.read_text()
        pub.publish(pass_message.to_cdr(pd))
        assert probe.spin_until(lambda: macs and shapes, 60, [proc]), log.read_text()
    finally:
        codes = demo.stop([proc])
        for s in subs:
            probe.destroy_subscription(s)
        probe.destroy_publisher(pub)
    assert codes == [0], log.read_text()
    assert abs(macs[0] - paper.mac_mean) <= 1e-9
    n = len(paper.mode_shapes)
    rows = np.reshape(shapes[0].data, (n, -1))
    assert np.allclose(np.linalg.norm(rows, axis=1), 2.0)  # the toy's shapes of norm 2, not the paper's
    assert "toy_unit_norm" in log.read_text() and "('toy_unit_norm.norm', 2.0)" in log.read_text()


@pytest.mark.parametrize(("exe", "params", "words"), [
    ("estimator", {"robust.smoothing": 0.01}, "parameter robust.smoothing is a setting of method robust, but the "
                                              "method is paper: select method robust or drop the setting"),
    ("sync", {"robust.smoothing": 0.01}, "robust.smoothing is a setting of method robust"),
    ("estimator", {"method": "robust", "robust.smoothin": 0.01}, "robust.smoothin"),
])
def test_a_setting_of_another_method_stops_the_node_in_one_line(exe, params, words):
    """-p robust.smoothing:=0.01 with method paper changes nothing: both nodes refuse it at start-up."""
    import subprocess

    r = subprocess.run(demo.node_command(exe, params), capture_output=True, text=True, timeout=90)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr


def test_live_robust_method_equals_offline_on_datasheet_sensors(probe, graph):
    """simulator (realistic sensors: noise, dropouts, wheel error, +-2 % speed, 1 cm counts) -> sync ->
    estimator with method robust: the published MAC equals the offline core's to 1e-9."""
    from support.collect import Collect

    from bridge_monitor.estimation import EstimatorConfig, estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    offline = estimate(simulate(load_scenario("realistic")).pass_data, EstimatorConfig(method="robust"))
    assert offline.valid and offline.method == "robust"
    c = Collect(probe)
    try:
        procs = [
            graph.start("sync"),
            graph.start("estimator", {"method": "robust"}),
            graph.start("simulator", {"scenario": "realistic", "rate_factor": 0.0, "min_subscribers": 1}),
        ]
        assert probe.spin_until(lambda: c.mac and c.shapes, 90, procs[:2]), graph.log_text()
        assert abs(c.mac[0] - offline.mac_mean) <= 1e-9, (c.mac[0], offline.mac_mean)
        flat = [x for row in offline.mode_shapes for x in row]
        assert np.allclose(c.shapes[0].data, flat, atol=1e-9)
    finally:
        c.close()


def test_live_field_method_equals_offline_with_a_wide_sync_window(probe, graph):
    """simulator (default scenario, 1 % wheels) -> sync (margin 3 m, wider than field's widened crop of
    2.5 m) -> estimator with method field: the published MAC equals the offline core's to 1e-9."""
    from support.collect import Collect

    from bridge_monitor.estimation import EstimatorConfig, estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    wheel = "sensors.odometry.wheel_circumference_error=0.01"
    offline = estimate(simulate(load_scenario("intact", overrides=[wheel])).pass_data, EstimatorConfig(method="field"))
    assert offline.valid and offline.method == "field"
    c = Collect(probe)
    try:
        procs = [
            graph.start("sync", {"margin": 3.0}),
            graph.start("estimator", {"method": "field"}),
            graph.start("simulator", {"scenario": "intact", "set": [wheel], "rate_factor": 0.0,
                                      "min_subscribers": 1}),
        ]
        assert probe.spin_until(lambda: c.mac and c.shapes, 90, procs[:2]), graph.log_text()
        assert abs(c.mac[0] - offline.mac_mean) <= 1e-9, (c.mac[0], offline.mac_mean)
    finally:
        c.close()
