"""The estimator settings as node parameters: generated from the schema (ranges in the descriptors), the
same on the estimator and the sync node, one shared block in config/estimation.yaml, and over real DDS
a non-default crop and knot spacing on both nodes give the offline result bit for bit."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from ruamel.yaml import YAML
from support.rosproc import start

from bridge_monitor.estimation import EstimatorConfig
from bridge_monitor.estimation.config import SCHEMA, flatten, to_parameters
from bridge_monitor.ros import demo, estimator_node, sync_node
from bridge_monitor.ros import estimation_params as EP
from bridge_monitor.ros import params as P

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT / "config" / "estimation.yaml"


def test_both_nodes_declare_every_field_with_the_same_default():
    want = to_parameters(EstimatorConfig())
    for specs in (estimator_node.SPECS, sync_node.SPECS):
        by_name = {s.name: s for s in specs}
        for name, default in want.items():
            assert by_name[name].default == default and type(by_name[name].default) is type(default), name
    # one name per setting: the field's (fixed_point_count, 0 = automatic)
    est = {s.name: s for s in estimator_node.SPECS}
    assert (est["fixed_point_count"].default, est["method"].default, est["threshold"].default) == (0, "paper", 0.985)
    assert all(est[n].read_only for n in want)  # no estimator setting changes at run time (a peer could call it)
    assert all(s.read_only for s in sync_node.SPECS if s.name in want)


def test_declared_descriptors_carry_the_ranges_and_choices(probe):
    import rclpy

    node = rclpy.create_node("estimation_params_probe")
    try:
        P.declare(node, EP.specs())
        for key in SCHEMA:
            d = node.describe_parameter(key.param_name)
            if key.kind is float:
                r = d.floating_point_range[0]
                assert (r.from_value, r.to_value) == (key.low, key.high), key.path
            elif key.kind is int:
                r = d.integer_range[0]
                assert (r.from_value, r.to_value) == ((0 if key.optional else key.low), key.high), key.path
            elif key.kind is str:
                assert d.additional_constraints == "one of: " + ", ".join(key.choice_list()), key.path
            assert d.read_only
        assert node.describe_parameter("accel_range").floating_point_range[0].to_value == math.inf
        assert "0 = automatic" in node.describe_parameter("fixed_point_count").description
        assert "paper" in node.describe_parameter("method").additional_constraints
    finally:
        node.destroy_node()


class _Log:
    def __init__(self):
        self.lines = []

    def warning(self, text, **_):
        self.lines.append(text)


def test_the_former_name_fixed_points_is_taken_with_a_deprecation_warning(probe):
    """A parameters file or ``-p`` with ``fixed_points`` (the name before fixed_point_count) still sets it,
    with one warning; both names at once are refused in one line."""
    import rclpy
    from rclpy.parameter import Parameter

    node = rclpy.create_node("old_name_probe", parameter_overrides=[Parameter("fixed_points", value=2)])
    log = _Log()
    node.get_logger = lambda: log
    try:
        values = P.declare(node, EP.specs())
        assert values["fixed_point_count"] == 2 and node.get_parameter("fixed_point_count").value == 2
        assert not node.has_parameter("fixed_points")
        assert log.lines == ["parameter fixed_points is deprecated: it is now fixed_point_count (same meaning and "
                             "values; the old name will go)"]
    finally:
        node.destroy_node()
    both = rclpy.create_node("both_names_probe", parameter_overrides=[Parameter("fixed_points", value=2),
                                                                      Parameter("fixed_point_count", value=3)])
    try:
        with pytest.raises(P.StartupError, match=r"^give parameter fixed_point_count or its former name "
                                                 r"fixed_points, not both$"):
            P.declare(both, EP.specs())
    finally:
        both.destroy_node()


def test_parameter_checks_refuse_what_the_config_refuses():
    by_name = {s.name: s for s in EP.specs()}
    assert "must be > 0 s" in by_name["knot_spacing_s"].problem(0.0)
    assert by_name["fixed_point_count"].problem(0) is None and by_name["fixed_point_count"].problem(2) is None
    assert "must be one of" in by_name["position_method"].problem("spline")
    assert EP.config({"fixed_point_count": 0, "knot_spacing_s": 0.2, "route": ""}) == EstimatorConfig(
        knot_spacing_s=0.2)


def test_shared_block_is_every_field_at_its_default_and_both_nodes_get_it():
    doc = YAML(typ="safe", pure=True).load(SHARED.read_text())
    assert list(doc) == ["/**"]
    assert flatten(doc["/**"]["ros__parameters"]) == to_parameters(EstimatorConfig())  # methods': nested maps
    estimator_section = yaml.safe_load((ROOT / "config" / "bridge_monitor.yaml").read_text())["/**/estimator"]
    assert not set(estimator_section["ros__parameters"]) & set(EP.names())  # one place only
    tree = ast.parse((ROOT / "launch" / "bridge_monitor.launch.py").read_text())
    given = {}
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            given[ast.literal_eval(kw["executable"])] = [getattr(e, "id", None) for e in kw["parameters"].elts]
    assert "estimation" in given["sync"] and "estimation" in given["estimator"]
    assert "estimation" not in given["simulator"] and "estimation" not in given["dashboard"]


@pytest.mark.slow
def test_a_bad_shared_value_stops_both_nodes_with_one_line(tmp_path):
    import subprocess

    bad = tmp_path / "estimation.yaml"
    bad.write_text(SHARED.read_text().replace("knot_spacing_s: 0.1 ", "knot_spacing_s: 0.0 "))
    for exe in ("sync", "estimator"):
        r = subprocess.run(demo.node_command(exe, params_file=bad), capture_output=True, text=True, timeout=90)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "knot_spacing_s must be > 0 s" in lines[0], r.stderr


@pytest.mark.ros
def test_live_non_default_crop_equals_offline_bit_for_bit(probe, graph, tmp_path):
    """sync and estimator both given the shared block with integration_margin_m 2 m, knot_spacing_s 0.2 s and
    position_method feasible (whose fit uses samples after the crop end, which the default 'auto' does not for
    a constant speed): the published MAC and shapes are the offline core's on the full record, bit for bit.
    A sync node that decided the exit tail with the default settings would end the windows at the crop end."""
    from support.collect import Collect

    from bridge_monitor.estimation import estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    config = EstimatorConfig(integration_margin_m=2.0, knot_spacing_s=0.2, position_method="feasible")
    record = simulate(load_scenario("intact")).pass_data
    offline = estimate(record, config)
    assert offline.valid and offline.mac_mean != estimate(record).mac_mean
    shared = tmp_path / "estimation.yaml"
    text = SHARED.read_text()
    for old, new in (("integration_margin_m: 1.0 ", "integration_margin_m: 2.0 "),
                     ("knot_spacing_s: 0.1 ", "knot_spacing_s: 0.2 "),
                     ("position_method: auto ", "position_method: feasible ")):
        assert old in text
        text = text.replace(old, new)
    shared.write_text(text)
    c = Collect(probe)
    try:
        for exe, params in (("sync", {"margin": 2.0}), ("estimator", None)):
            log = tmp_path / f"{exe}.log"
            graph.procs.append(start(demo.node_command(exe, params, params_file=shared), log))
            graph.logs.append(log)
        graph.start("simulator", {"scenario": "intact", "rate_factor": 0.0, "min_subscribers": 1})
        assert probe.spin_until(lambda: c.mac and c.shapes, 90, graph.procs[:2]), graph.log_text()
        assert c.mac[0] == offline.mac_mean, (c.mac[0], offline.mac_mean)
        assert np.array_equal(c.shapes[0].data, [x for row in offline.mode_shapes for x in row])
        assert "estimator crop 2.0 m, knots 0.2 s, position fit feasible" in (tmp_path / "sync.log").read_text()
    finally:
        c.close()
