"""Eq. 7 in the field method (leader_line by default; vehicle_clocks with a limit on the follower's velocity
error) and the field method's keys.

The drift Step 1 leaves in a pair's difference is alpha + beta t_k + gamma tau(t_k), gamma the follower's
vertical velocity error (Step 1 integrates from zero velocity). Where tau varies only by a position error of
the convoy (1e-5 s, a 0.1 mm error at 10 m/s), the tau column is nearly a combination of 1 and t at the
fit points and an unlimited fit turns the noise there into a large drift on the bridge.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bridge_monitor.cli.estimation_args import _parse
from bridge_monitor.errors import InputError
from bridge_monitor.estimation import EstimatorConfig, methods
from bridge_monitor.estimation.config import from_parameters, to_parameters
from bridge_monitor.estimation.field.method import FieldConfig, FieldEstimator
from bridge_monitor.estimation.step2_roughness_cancellation import PLAUSIBLE_VELOCITY_ERROR, drift_operator
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import ScenarioError, load_scenario

RATE, V, L, MARGIN, SPACING = 1000.0, 10.0, 30.0, 1.0, 1.0


def _pair(tau_of_t):
    """A constant-speed leader over [-MARGIN, L + MARGIN]: grid times, fit times (crossings + margins), and the
    follower's times at both."""
    t = np.arange(-MARGIN / V, (L + MARGIN) / V, 1.0 / RATE)
    x = V * t
    t_in, t_out = 0.0, L / V
    off = (x < 0.0) | (x > L)
    t_fit = np.concatenate([[t_in, t_out], t[off]])
    return t, t + tau_of_t(t), t_fit, t_fit + tau_of_t(t_fit), t_in, t_out


def test_a_position_error_in_tau_no_longer_carries_the_noise_onto_the_bridge():
    """tau off by a 0.26 mm mid-record bump (2.6e-5 s, as the field positions of seed 2 in docs/field_estimator.md),
    the true drift a line, 5 um of random-walk noise at the fit points: the unlimited fit asks for a follower
    velocity error of tens of m/s (a vehicle body moves at < 0.3 m/s) and moves dy on the bridge by far more
    than the noise; the limited fit falls back to the line, whose error is of the order of the noise."""
    span = L / V + 2 * MARGIN / V
    bump = lambda t: SPACING / V + 2.6e-5 * np.sin(np.pi * (t + MARGIN / V) / span) ** 4  # noqa: E731
    t, tf, t_fit, tf_fit, t_in, t_out = _pair(bump)
    rng = np.random.default_rng(3)
    line = lambda s: 1e-3 + 2e-3 * s  # noqa: E731
    noise = np.cumsum(rng.normal(0.0, 1.0, t_fit.size))
    e_fit = line(t_fit) + 5e-6 * noise / np.std(noise)
    free = drift_operator(t, tf, t_fit, tf_fit, t_in, t_out, "vehicle_clocks")
    limited = drift_operator(t, tf, t_fit, tf_fit, t_in, t_out, "vehicle_clocks", PLAUSIBLE_VELOCITY_ERROR)
    gamma = (free.coef @ e_fit)[2] / free.tau_scale
    assert free.grid.shape[1] == 3 and abs(gamma) > 10 * PLAUSIBLE_VELOCITY_ERROR
    on = (t >= t_in) & (t <= t_out)
    err_free = np.abs(free.remove(line(t), e_fit))[on].max()
    err_limited = np.abs(limited.remove(line(t), e_fit))[on].max()
    assert err_limited < 2e-5 and err_free > 10 * err_limited, (err_free, err_limited)


def test_a_real_speed_change_is_fitted_as_before():
    """+-2 % speed makes tau vary by ~4 ms; a follower velocity error of 0.3 m/s (the realistic convoy's fits
    reach 0.55 m/s) is inside the limit: the limited operator gives the unlimited one's result bit for bit,
    and noise-free both remove the drift exactly."""
    tau = lambda t: SPACING / V * (1.0 + 0.02 * np.sin(2 * np.pi * t / 2.0))  # noqa: E731
    t, tf, t_fit, tf_fit, t_in, t_out = _pair(tau)
    drift = lambda s, sf: 1e-3 + 2e-3 * s - 0.3 * sf  # noqa: E731  alpha + b_i t_k - b_f t_f
    free = drift_operator(t, tf, t_fit, tf_fit, t_in, t_out, "vehicle_clocks")
    limited = drift_operator(t, tf, t_fit, tf_fit, t_in, t_out, "vehicle_clocks", PLAUSIBLE_VELOCITY_ERROR)
    e_fit = drift(t_fit, tf_fit)
    a, b = free.remove(drift(t, tf), e_fit), limited.remove(drift(t, tf), e_fit)
    assert np.array_equal(a, b)
    assert np.abs(a).max() < 1e-12


@pytest.fixture(scope="module")
def noisy_one_percent():
    sc = load_scenario("intact", ["sensors.accelerometer.noise_density=9.80665e-4",
                                  "sensors.odometry.wheel_circumference_error=0.01"])
    return sc, simulate(sc).pass_for_seed(2)


def test_the_field_tail_pass_is_gone(noisy_one_percent):
    """Seed 2 of accelerometer noise with 1 % wheels was field's third-lowest intact pass (0.8881 with the
    unlimited vehicle_clocks fit; robust on the true positions 0.9969, docs/field_estimator.md): field's
    default (leader_line) and vehicle_clocks with the default limit both score like the true positions; the
    unlimited fit still shows the tail."""
    sc, p = noisy_one_percent
    cfg = dataclasses.replace(sc.estimator_config(), method="field")
    fixed = methods.create(cfg).run(p)
    limited = methods.create(cfg.with_settings({"field.drift_model": "vehicle_clocks"})).run(p)
    old = methods.create(dataclasses.replace(cfg, drift_velocity_limit=math.inf).with_settings(
        {"field.drift_model": "vehicle_clocks"})).run(p)
    assert fixed.window["drift_model"] == "leader_line"
    assert limited.window["drift_velocity_limit"] == PLAUSIBLE_VELOCITY_ERROR
    assert old.window["drift_velocity_limit"] == math.inf
    assert fixed.mac_mean > 0.99 and limited.mac_mean > 0.99 and old.mac_mean < 0.95, (
        fixed.mac_mean, limited.mac_mean, old.mac_mean)


DATASHEET = ["convoy.trucks.enabled=true", "sensors.accelerometer.noise_density=9.80665e-4",
             "sensors.accelerometer.bias=0.01", "sensors.accelerometer.bias_drift=1e-05", "sensors.laser.noise=2e-05",
             "sensors.odometry.wheel_circumference_error=0.0002", "sensors.laser.dropout=0.001",
             "sensors.laser.resolution=1e-06", "sensors.odometry_resolution=0.01",
             "sensors.accelerometer.range=156.9064"]


def test_the_datasheet_tail_pass_is_gone():
    """The field study's datasheet sensors at a constant speed, seed 2000023: field's lowest intact pass with
    vehicle_clocks (0.9184; robust 0.9997), the tau column there being 1 cm counts' and the corrections'
    position error (its fits ask for < 2 m/s, so the limit does not catch it); leader_line, field's default,
    gives robust's figure to 1e-3 (the true tau is constant, where leader_line is exact)."""
    sc = load_scenario("intact", DATASHEET)
    p = simulate(sc).pass_for_seed(2000023)
    cfg = dataclasses.replace(sc.estimator_config(), method="field")
    clocks = methods.create(cfg.with_settings({"field.drift_model": "vehicle_clocks"})).run(p)
    field = methods.create(cfg).run(p)
    robust = methods.create(dataclasses.replace(cfg, method="robust")).run(p)
    assert clocks.mac_mean < 0.95 and abs(field.mac_mean - robust.mac_mean) < 1e-3, (
        clocks.mac_mean, field.mac_mean, robust.mac_mean)


# -- the keys -----------------------------------------------------------------------------------------------
def test_field_keys_reach_the_method_from_scenario_cli_and_node_parameters():
    sc = load_scenario("intact", ["estimation.field.scale_max=5.0e-2", "estimation.field.frame=leader",
                                  "estimation.field.quantum=0.01", "estimation.drift_velocity_limit=1"])
    cfg = sc.estimator_config()
    assert FieldEstimator(cfg).field == FieldConfig(scale_max=0.05, frame="leader", quantum=0.01)
    assert FieldEstimator(cfg).drift_velocity_limit == 1.0
    assert "\n  field:\n    frame: leader\n    quantum: 0.01\n    scale_max: 0.05\n" in sc.to_yaml()  # nested, by name
    assert load_scenario("intact").estimator_config() == EstimatorConfig()
    assert _parse("field.max_shift=0.2") == ("field.max_shift", 0.2)
    assert _parse("estimation.field.frame=leader") == ("field.frame", "leader")
    params = to_parameters(cfg)
    assert params["field.quantum"] == 0.01 and to_parameters(EstimatorConfig())["field.quantum"] == 0.0
    assert EstimatorConfig.from_mapping(from_parameters(params)) == cfg
    assert from_parameters({"field.quantum": 0.0, "drift_velocity_limit": 0.0}) == {
        "field.quantum": None, "drift_velocity_limit": None}
    assert FieldEstimator().field == FieldConfig() and FieldEstimator().drift_velocity_limit == 2.0
    assert FieldEstimator().drift_model == "leader_line"
    clocks = EstimatorConfig(settings={"field.drift_model": "vehicle_clocks"})
    assert FieldEstimator(clocks).drift_model == "vehicle_clocks"


def test_the_former_flat_field_keys_are_taken_with_a_deprecation_line(capsys):
    """field_<key> (before the method's settings were its own): the same setting, with one warning line."""
    import warnings

    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        sc = load_scenario("intact", ["estimation.field_scale_max=5.0e-2"])
    assert sc.estimator_config().setting("field.scale_max") == 0.05
    assert [str(w.message) for w in said] == [
        "parameter estimation.field_scale_max is deprecated: it is now estimation.field.scale_max (same meaning "
        "and values; the old name will go)"]
    assert _parse("field_frame=leader") == ("field.frame", "leader")
    assert capsys.readouterr().err == ("bridge-monitor: warning: --estimation: parameter field_frame is deprecated: "
                                       "it is now field.frame (same meaning and values; the old name will go)\n")
    lines = []
    assert from_parameters({"field_quantum": 0.01}, warn=lines.append) == {"field.quantum": 0.01}
    assert lines == ["parameter field_quantum is deprecated: it is now field.quantum (same meaning and values; "
                     "the old name will go)"]
    with pytest.raises(InputError, match=r"^give field.quantum or its former name field_quantum, not both$"):
        from_parameters({"field_quantum": 0.01, "field.quantum": 0.02})


@pytest.mark.parametrize("override, words", [
    ("estimation.field.scale_max=0.5", "estimation.field.scale_max: must be <= 0.2, got 0.5"),
    ("estimation.field.frame=convoi", "estimation.field.frame: must be one of convoy, leader, got 'convoi'"),
    ("estimation.field.quantum=1", "estimation.field.quantum: must be < 1 m, got 1"),
    ("estimation.drift_velocity_limit=-1", "estimation.drift_velocity_limit: must be > 0 m/s, got -1"),
    ("estimation.field.drift_model=line", "estimation.field.drift_model: must be one of vehicle_clocks, leader_line"),
    ("estimation.field.scale=0.1", "estimation.field.scale: unknown key (did you mean 'estimation.field.scale_max'?)"),
])
def test_a_bad_field_key_is_one_line_naming_it(override, words):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("intact", [override])
    assert words in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    with pytest.raises(InputError, match=r"^--estimation field.max_shift: must be > 0 m, got 0.0$"):
        _parse("field.max_shift=0")
