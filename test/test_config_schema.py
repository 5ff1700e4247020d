"""The one typed configuration: the shared Key schema, the estimator config generated from it, the
scenario's estimation: section and --set, with YAML 1.2 values and one-line errors naming the key."""

from __future__ import annotations

import dataclasses
import math

import pytest
import yaml

from bridge_monitor.config_schema import Key, Refused, coerce
from bridge_monitor.errors import InputError, ScenarioError
from bridge_monitor.estimation import EstimatorConfig
from bridge_monitor.estimation.config import KEYS, SCHEMA, from_parameters, setting_keys, to_parameters
from bridge_monitor.simulation.scenario import estimation_keys, load_scenario, parse_override


def test_every_field_is_declared_once_with_its_default():
    fields = [f for f in dataclasses.fields(EstimatorConfig) if f.name != "settings"]  # settings: the methods'
    assert [f.name for f in fields] == [k.path for k in SCHEMA]
    for f in fields:
        assert f.default == KEYS[f.name].default and f.metadata["key"] is KEYS[f.name]
    # today's defaults, kept
    c = EstimatorConfig()
    assert (c.integration_margin_m, c.fixed_point_count, c.pairing, c.threshold, c.knot_spacing_s, c.method) == (
        1.0, None, "index", 0.985, 0.1, "paper")
    assert c.accel_range == 4 * 9.80665 and c.max_gap_s == 0.0025 and c.min_window_samples == 20


@pytest.mark.parametrize(("field", "value", "words"), [
    ("threshold", 1.5, "must be <= 1"),
    ("knot_spacing_s", 0.0, "must be > 0 s"),
    ("integration_margin_m", -0.1, "must be >= 0 m"),
    ("fixed_point_count", 0, "must be >= 1"),
    ("fixed_point_count", True, "must be a number"),
    ("dummy_ends", 1, "must be true or false"),
    ("pairing", "nearest", "must be one of index, best"),
    ("drift_model", "x", "must be one of vehicle_clocks, leader_line"),
    ("position_method", "spline", "must be one of auto, lsq, feasible"),
    ("min_window_samples", 2, "must be >= 3"),
    ("min_window_samples", 20.5, "must be a whole number"),
    ("gravity", float("nan"), "must be a finite number"),
    ("accel_range", -1.0, "must be > 0"),
])
def test_bad_values_name_the_key_in_one_line(field, value, words):
    with pytest.raises(InputError, match=f"^estimation config: {field} {words}") as info:
        EstimatorConfig(**{field: value})
    assert "\n" not in str(info.value)


def test_values_are_typed_and_infinity_is_off():
    c = EstimatorConfig(integration_margin_m=2, fixed_point_count=2.0, accel_range=math.inf)
    assert type(c.integration_margin_m) is float and c.fixed_point_count == 2 and type(c.fixed_point_count) is int
    assert c.changed() == {"integration_margin_m": 2.0, "fixed_point_count": 2, "accel_range": math.inf}


def test_unknown_key_suggests_the_close_one():
    with pytest.raises(InputError, match=r"setting 'knot_spacing' \(did you mean 'knot_spacing_s'\?\)"):
        EstimatorConfig.from_mapping({"knot_spacing": 0.2})


def test_key_checks_ranges_and_choices():
    k = Key("a.b", float, 1.0, "m", "x", 0, 10, high_exclusive=True)
    assert coerce(k, 3) == 3.0 and type(coerce(k, 3)) is float
    for bad, why in ((0, "> 0 m"), (10, "< 10 m"), ("1", "expected a number"), (True, "expected a number")):
        with pytest.raises(Refused, match=why):
            coerce(k, bad)
    assert Key("c", str, "x", "-", "", choices=lambda: ("x", "y")).choice_list() == ("x", "y")
    assert Key("n", int, None, "-", "", 1, 5, low_inclusive=True, optional=True).range_text() == "[1, 5], null: auto"


def test_node_parameters_round_trip_with_zero_for_automatic():
    c = EstimatorConfig(fixed_point_count=3, knot_spacing_s=0.2)
    params = to_parameters(c)
    assert params["fixed_point_count"] == 3 and "fixed_points" not in params  # one name per setting
    assert EstimatorConfig.from_mapping(from_parameters(params)) == c
    assert from_parameters({"fixed_point_count": 0}) == {"fixed_point_count": None}
    with pytest.raises(InputError, match=r"'fixed_point' \(did you mean 'fixed_point_count'\?\)"):
        from_parameters({"fixed_point": 1})


def test_the_former_parameter_name_is_taken_with_a_deprecation_line(tmp_path, capsys):
    said = []
    assert from_parameters({"fixed_points": 2}, warn=said.append) == {"fixed_point_count": 2}
    assert said == ["parameter fixed_points is deprecated: it is now fixed_point_count (same meaning and values; "
                    "the old name will go)"]
    with pytest.raises(InputError, match=r"^give fixed_point_count or its former name fixed_points, not both$"):
        from_parameters({"fixed_points": 2, "fixed_point_count": 3})
    from bridge_monitor.cli.estimation_args import load_file  # a ROS parameters file written before the rename

    f = tmp_path / "old.yaml"
    f.write_text("/**:\n  ros__parameters:\n    fixed_points: 2\n    pairing: best\n")
    assert load_file(f) == {"fixed_point_count": 2, "pairing": "best"}
    assert capsys.readouterr().err == (f"bridge-monitor: warning: --estimation-file '{f}': parameter fixed_points is "
                                       "deprecated: it is now fixed_point_count (same meaning and values; the old "
                                       "name will go)\n")


# -- the scenario's estimation: section ------------------------------------------------------------------

def test_scenario_estimation_section_gives_the_config():
    sc = load_scenario("intact", ["estimation.knot_spacing_s=0.2", "estimation.fixed_point_count=2"])
    assert sc.estimator_config() == EstimatorConfig(knot_spacing_s=0.2, fixed_point_count=2)
    assert sc["estimation.knot_spacing_s"] == 0.2 and sc["estimation.pairing"] == "index"
    assert load_scenario("intact").estimator_config() == EstimatorConfig()
    assert set(estimation_keys()) == {f"estimation.{k.path}" for k in SCHEMA} | {
        f"estimation.{name}" for name in setting_keys()}


def test_a_file_section_is_read(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("convoy:\n  speed: 12\nestimation:\n  integration_margin_m: 2\n  method: robust\n")
    sc = load_scenario(f)
    assert sc.estimator_config() == EstimatorConfig(integration_margin_m=2.0, method="robust")
    assert "estimation:\n  integration_margin_m: 2.0\n  method: robust\n" in sc.to_yaml()


def test_without_the_section_the_scenario_is_what_it_was():
    """Bags embed to_yaml: no section (or only default values) gives the same tree and text."""
    plain = load_scenario("intact")
    same = load_scenario("intact", ["estimation.threshold=0.985", "estimation.fixed_point_count=null"])
    assert "estimation" not in plain.to_dict() and same == plain and same.to_yaml() == plain.to_yaml()
    assert "estimation" not in yaml.safe_load(plain.to_yaml())


BAD_SECTION = {
    "estimation.knot_spacing=0.2": "estimation.knot_spacing: unknown key (did you mean 'estimation.knot_spacing_s'?)",
    "estimation.threshold=2": "estimation.threshold: must be <= 1, got 2",
    "estimation.dummy_ends=yes": "estimation.dummy_ends: expected true or false, got 'yes'",
    "estimation.dummy_ends=on": "estimation.dummy_ends: expected true or false, got 'on'",
    "estimation.pairing=best_mac": "estimation.pairing: must be one of index, best, got 'best_mac'",
    "estimation.laser_min_range=6": "laser_min_range must satisfy 0 <= laser_min_range < laser_max_range",
}


def _refusal(override: str) -> str:
    try:
        load_scenario("intact", [override])
    except ScenarioError as exc:
        return str(exc)
    raise AssertionError(f"{override} was accepted")


def test_bad_estimation_keys_are_one_line():
    for override, message in BAD_SECTION.items():
        text = _refusal(override)
        assert message in text and "\n" not in text, (override, text)


def test_yaml_12_values():
    """3.0e10, 1e2 and .5 are floats; yes/no/on are strings (refused for booleans)."""
    assert parse_override("estimation.gravity=1e2") == ("estimation.gravity", 100.0)
    assert parse_override("estimation.knot_spacing_s=.5") == ("estimation.knot_spacing_s", 0.5)
    assert parse_override("bridge.flexural_rigidity=3.0e10") == ("bridge.flexural_rigidity", 3.0e10)
    assert parse_override("estimation.accel_range=inf") == ("estimation.accel_range", math.inf)
    assert load_scenario("intact", ["estimation.knot_spacing_s=.5"]).estimator_config().knot_spacing_s == 0.5
    for word in ("yes", "no", "on", "off"):
        assert parse_override(f"estimation.dummy_ends={word}")[1] == word


def test_set_needs_key_equals_value():
    with pytest.raises(ScenarioError, match=r"--set 'estimation.knot_spacing_s': expected KEY=VALUE"):
        parse_override("estimation.knot_spacing_s")


def test_docs_tables_list_every_setting_with_its_default():
    import re
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    est = (docs / "estimation.md").read_text()
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `([a-z_.]+)` \| `([^`]*)` \|", est, re.M)}
    ros = (docs / "ros.md").read_text()
    params = {m.group(1): m.group(2) for m in re.finditer(r"^\| `([a-z_.]+)` \| `([^`]*)` \|", ros, re.M)}
    def text(value, inf: str) -> str:
        if value is None or isinstance(value, bool):
            return {None: "null", True: "true", False: "false"}[value]
        return inf if value == math.inf else str(value)

    for key in (*SCHEMA, *setting_keys().values()):  # the methods' own settings as robust.smoothing
        assert rows.get(key.path) == text(key.default, "inf"), f"docs/estimation.md: {key.path}"
        node_default = to_parameters(EstimatorConfig())[key.param_name]
        assert params.get(key.param_name) == text(node_default, ".inf"), f"docs/ros.md: {key.param_name}"


# -- a method's own settings: estimation.<method>.<key> ---------------------------------------------------------

def test_a_methods_settings_in_a_scenario_file_nested_and_typed_as_people_type_them(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("estimation:\n  method: robust\n  robust:\n    smoothing: 1.0e-2\n    band_low_hz: 1\n")
    sc = load_scenario(f)
    config = sc.estimator_config()
    assert config.settings == (("robust.band_low_hz", 1.0), ("robust.smoothing", 0.01))
    assert config.settings_of("robust")["smoothing"] == 0.01 and config.setting("robust.pad_s") == 1.0
    assert sc["estimation.robust.smoothing"] == 0.01 and sc["estimation.robust.window"] == "bridge"
    again = tmp_path / "again.yaml"
    again.write_text(sc.to_yaml())
    assert load_scenario(again).estimator_config() == config  # to_yaml writes the nested form back


def test_a_methods_setting_at_its_default_leaves_the_scenario_as_it_was():
    plain = load_scenario("intact")
    same = load_scenario("intact", ["estimation.robust.smoothing=3.0e-3", "estimation.field.quantum=null"])
    assert same == plain and same.to_yaml() == plain.to_yaml() and same.estimator_config() == EstimatorConfig()


def test_an_estimation_file_takes_nested_settings_and_former_names(tmp_path, capsys):
    from bridge_monitor.cli.estimation_args import load_file

    section = tmp_path / "section.yaml"
    section.write_text("estimation:\n  method: field\n  field:\n    frame: leader\n  field_scale_max: 0.05\n")
    assert load_file(section) == {"method": "field", "field.frame": "leader", "field.scale_max": 0.05}
    assert "field_scale_max is deprecated: it is now field.scale_max" in capsys.readouterr().err
    ros = tmp_path / "params.yaml"  # a ROS parameters file: the namespaced parameter as a nested map
    ros.write_text("/**:\n  ros__parameters:\n    method: robust\n    robust:\n      smoothing: 0.01\n"
                   "      sine_terms: 0\n")
    assert load_file(ros) == {"method": "robust", "robust.smoothing": 0.01, "robust.sine_terms": None}
    ros.write_text("/**:\n  ros__parameters:\n    robust:\n      smothing: 0.01\n")
    with pytest.raises(InputError, match=r"unknown estimation parameter 'robust.smothing' \(did you mean "
                                         r"'robust.smoothing'\?\)$"):
        load_file(ros)


def test_a_setting_of_another_method_is_kept_by_the_core_and_named_for_the_shells():
    config = EstimatorConfig(method="paper", settings={"robust.smoothing": 0.01})
    assert config.settings == (("robust.smoothing", 0.01),)
    assert config.foreign_settings() == ("robust.smoothing is a setting of method robust, but the method is paper: "
                                         "select method robust or drop the setting")
    assert dataclasses.replace(config, method="robust").foreign_settings() is None
    with pytest.raises(InputError, match=r"^estimation config: robust.smoothing must be >= 0, got -1.0$"):
        EstimatorConfig(settings={"robust.smoothing": -1})
    with pytest.raises(InputError, match=r"^estimation config: robust.smooth is no method's setting \(did you mean "
                                         r"'robust.smoothing'\?\)$"):
        EstimatorConfig(settings={"robust.smooth": 1})
