"""Steps 1-4 end to end on a synthetic pass built from prescribed physics, and every bad-input case."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from support.synthetic_pass import make_synthetic

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import (
    Estimator,
    EstimatorConfig,
    estimate,
    load_baseline,
    save_baseline,
    sine_baseline,
)
from bridge_monitor.pass_data import PassData


def truth_dy(syn, grid, moving):
    """Analytical Eq. 9: sum_l phi_l(x_i) (q_l(t_k) - q_l(t_f)) at the TRUE positions, t_f from the true motion."""
    out = np.empty((moving.shape[1], len(grid)))
    for i in range(moving.shape[1]):
        x = np.interp(grid, syn.times, syn.positions[i])
        tf = np.interp(x, syn.positions[i + 1], syn.times)
        out[i] = np.sum(syn.shapes(x - syn.start) * (syn.modal(grid) - syn.modal(tf)), axis=-1)
    return out


@pytest.mark.parametrize(
    "kw", [{}, {"speed": 13.0}, {"jitter": 0.2}, {"speed_variation": 0.02}, {"own_clocks": True, "speed": 13.0}]
)
def test_step2_equals_the_analytical_difference(kw):
    syn = make_synthetic(**kw)
    inter = Estimator().intermediates(syn.pass_data)
    true = truth_dy(syn, inter.grid, inter.moving)
    rel = np.linalg.norm(inter.dy - true, axis=1) / np.linalg.norm(true, axis=1)
    assert np.all(rel < 0.01), rel


def test_synthetic_sine_bridge_gives_sine_shapes(synthetic):
    a = estimate(synthetic.pass_data)
    assert a.valid and a.reason is None and a.state == "consistent"
    assert a.mac_mean > 0.999
    assert len(a.mode_shapes) == 3 and all(max(abs(v) for v in s) == 1.0 for s in a.mode_shapes)
    assert a.positions_m == pytest.approx([7.5, 15.0, 22.5])
    assert a.singular_values[0] > a.singular_values[1] > a.singular_values[2]
    w = a.window
    # leader clock: vehicle 3 (last moving point) at 7.5 m .. vehicle 1 at 22.5 m; tau = spacing / speed
    assert w["tau_s"] == pytest.approx(0.1, abs=1e-4)
    t3 = np.interp(synthetic.start + 7.5, synthetic.positions[2], synthetic.times)
    t1 = np.interp(synthetic.start + 22.5, synthetic.positions[0], synthetic.times)
    assert w["t_a"] == pytest.approx(t3, abs=1.1e-3) and w["t_b"] == pytest.approx(t1, abs=1.1e-3)
    d = json.loads(a.to_json())
    for key in ("mac_mean", "mac", "positions_m", "mode_shapes", "singular_values", "condition_number", "baseline",
                "valid", "reason", "state"):
        assert key in d
    assert set(d["condition_number"]) == {"max", "median"}


def test_vehicles_with_their_own_sample_instants():
    a = estimate(make_synthetic(own_clocks=True, speed_variation=0.02).pass_data)
    assert a.valid and a.mac_mean > 0.999


@pytest.mark.parametrize("n_ve", [3, 5])
def test_other_convoy_sizes(n_ve):
    a = estimate(make_synthetic(n_ve=n_ve).pass_data)
    assert a.valid and len(a.mac) == n_ve - 1
    assert a.positions_m == pytest.approx(list(30.0 * np.arange(1, n_ve) / n_ve))
    assert a.mac_mean > 0.99


def test_prepare_then_run_equals_estimate(synthetic):
    rng = np.random.default_rng(3)
    noisy = PassData(
        tuple(replace(v, specific_force=v.specific_force + rng.normal(0, 1e-3, len(v)),
                      laser_range=v.laser_range + rng.normal(0, 1e-6, len(v))) for v in synthetic.pass_data.vehicles),
        synthetic.pass_data.bridge_start, synthetic.pass_data.bridge_length,
    )
    est = Estimator()
    est.prepare(synthetic.pass_data)
    a = est.run(noisy).to_dict()
    b = estimate(noisy).to_dict()
    assert a == b
    assert a["mac_mean"] != estimate(synthetic.pass_data).mac_mean


def test_leader_line_drift_model_is_the_paper_eq7(synthetic):
    a = estimate(synthetic.pass_data, EstimatorConfig(drift_model="leader_line"))
    b = estimate(synthetic.pass_data)
    assert a.mac_mean == pytest.approx(b.mac_mean, abs=1e-4)  # constant speed: both exact


def test_baseline_roundtrip_and_mismatch(tmp_path, synthetic):
    a = estimate(synthetic.pass_data)
    path = tmp_path / "baseline.json"
    save_baseline(a, path)
    base = load_baseline(path)
    again = estimate(synthetic.pass_data, baseline=base)
    assert again.baseline == str(path)
    assert again.mac_mean == pytest.approx(1.0, abs=1e-12) and again.state == "consistent"
    # 4 vehicles give 3 quarter points; a 5-vehicle baseline (4 points) must be refused
    save_baseline(estimate(make_synthetic(n_ve=5).pass_data), tmp_path / "five.json")
    bad = estimate(synthetic.pass_data, baseline=load_baseline(tmp_path / "five.json"))
    assert not bad.valid and bad.mac_mean is None and "points" in bad.reason and bad.state == "invalid"
    two = sine_baseline([7.5, 15.0, 22.5], 30.0, 2)
    bad = estimate(synthetic.pass_data, baseline=two)
    assert not bad.valid and "2 modes" in bad.reason


@pytest.mark.parametrize(
    "content, message",
    [
        ("{", "not valid JSON"),
        ('{"positions_m": [1, 2]}', "needs 'positions_m' and 'mode_shapes'"),
        ('{"positions_m": [1, 2], "mode_shapes": [[1, 2, 3]]}', "one list of 2 values per mode"),
        ('{"positions_m": [1, 2], "mode_shapes": [[0, 0]]}', "all zeros"),
        ('{"positions_m": [1, "a"], "mode_shapes": [[1, 0]]}', "must be numbers"),
    ],
)
def test_bad_baseline_files(tmp_path, content, message):
    p = tmp_path / "b.json"
    p.write_text(content)
    with pytest.raises(InputError, match=message):
        load_baseline(p)
    with pytest.raises(InputError, match="cannot read"):
        load_baseline(tmp_path / "missing.json")


# ---- bad input ------------------------------------------------------------------------------
def _with(pass_data, v, **changes):
    vehicles = list(pass_data.vehicles)
    vehicles[v] = replace(vehicles[v], **changes)
    return PassData(tuple(vehicles), pass_data.bridge_start, pass_data.bridge_length)


def _set(arr, k, value):
    out = np.array(arr, dtype=float)
    out[k] = value
    return out


def _assert_invalid(a, *fragments):
    assert not a.valid and a.state == "invalid" and a.mac_mean is None and a.mac == []
    for f in fragments:
        assert f in a.reason, a.reason
    assert "\n" not in a.reason


@pytest.mark.parametrize(
    ("name", "value"),
    # A laser +inf is a missing sample (REP-117 no return), and so is an accelerometer +inf (beyond the default
    # 4 g full scale, accel_range), filled: test/estimation/test_missing_samples.py.
    [(n, v) for v in (np.nan, np.inf) for n in ("specific_force", "laser_range", "distance", "stamps")
     if not (n in ("laser_range", "specific_force") and v == np.inf)],
)
def test_nan_and_inf(synthetic, name, value):
    p = _with(synthetic.pass_data, 2, **{name: _set(getattr(synthetic.pass_data.vehicles[2], name), 1204, value)})
    _assert_invalid(estimate(p), "vehicle 3, sample 1204", name)


def test_noise_run_rejects_nan_too(synthetic):
    est = Estimator()
    est.prepare(synthetic.pass_data)
    p = _with(synthetic.pass_data, 1, laser_range=_set(synthetic.pass_data.vehicles[1].laser_range, 77, np.nan))
    _assert_invalid(est.run(p), "vehicle 2, sample 77", "laser_range")


def test_stamp_backwards(synthetic):
    t = synthetic.pass_data.vehicles[2].stamps
    _assert_invalid(estimate(_with(synthetic.pass_data, 2, stamps=_set(t, 1204, t[1202]))),
                    "vehicle 3, sample 1204", "stamp goes backwards")
    _assert_invalid(estimate(_with(synthetic.pass_data, 2, stamps=_set(t, 1204, t[1203]))), "stamp repeats")


def test_distance_backwards(synthetic):
    d = synthetic.pass_data.vehicles[0].distance
    _assert_invalid(estimate(_with(synthetic.pass_data, 0, distance=_set(d, 500, d[499] - 0.01))),
                    "vehicle 1, sample 500", "distance goes backwards")


def test_distance_may_stay_constant():
    syn = make_synthetic(resolution=0.03)  # 3 cm counts at 1 cm per sample: most samples repeat
    assert estimate(syn.pass_data).valid


def test_vehicle_that_never_crosses(synthetic):
    v = synthetic.pass_data.vehicles[1]
    keep = v.distance < synthetic.start - 0.5
    _assert_invalid(estimate(_with(synthetic.pass_data, 1, **{k: getattr(v, k)[keep] for k in
                                                              ("stamps", "specific_force", "laser_range", "distance",
                                                               "speed")})),
                    "vehicle 2 never crosses the bridge")


def test_pass_too_short(synthetic):
    v = synthetic.pass_data.vehicles[3]
    keep = v.distance < synthetic.start + 25.0  # record stops before the exit
    fields = ("stamps", "specific_force", "laser_range", "distance", "speed")
    p = _with(synthetic.pass_data, 3, **{k: getattr(v, k)[keep] for k in fields})
    _assert_invalid(estimate(p), f"vehicle 4, sample {int(keep.sum()) - 1}", "pass too short")


def test_pass_too_short_for_the_window():
    # 12 m spacing: the last moving point reaches 7.5 m after the first has passed 22.5 m
    _assert_invalid(estimate(make_synthetic(spacing=12.0, start=50.0).pass_data), "pass too short for the window")


def test_fewer_than_three_vehicles(synthetic):
    p = PassData(synthetic.pass_data.vehicles[:2], synthetic.start, synthetic.length)
    _assert_invalid(estimate(p), "need at least 3 vehicles, got 2")


def test_wrong_order(synthetic):
    v = list(synthetic.pass_data.vehicles)
    v[1], v[2] = v[2], v[1]
    _assert_invalid(estimate(PassData(tuple(v), synthetic.start, synthetic.length)), "vehicle 3, sample",
                    "wrong order")
    # with the spacing known: two opposite offsets are a swap as much as clocks, so both are named
    _assert_invalid(estimate(PassData(tuple(v), synthetic.start, synthetic.length),
                             EstimatorConfig(vehicle_spacing_m=synthetic.spacing)), "wrong order", "clocks offset")


def test_bad_config():
    with pytest.raises(InputError, match="pairing"):
        EstimatorConfig(pairing="nearest")
    with pytest.raises(InputError, match="unknown estimator setting 'treshold'"):
        EstimatorConfig.from_mapping({"treshold": 0.9})
    with pytest.raises(InputError, match="threshold"):
        EstimatorConfig(threshold=1.5)


def test_too_many_fixed_points(synthetic):
    _assert_invalid(estimate(synthetic.pass_data, EstimatorConfig(fixed_point_count=4)), "4 fixed points")


def test_run_prepares_afresh_for_another_bridge(synthetic):
    est = Estimator()
    est.prepare(synthetic.pass_data)
    moved = PassData(synthetic.pass_data.vehicles, synthetic.start + 0.5, synthetic.length)
    assert est.run(moved).to_dict() == estimate(moved).to_dict()


def test_fewer_fixed_points_than_moving_points(synthetic):
    # 2 fixed points (L/3, 2L/3) from 3 moving points: least squares through the pseudo-inverse of N
    a = estimate(synthetic.pass_data, EstimatorConfig(fixed_point_count=2))
    assert a.valid and a.positions_m == pytest.approx([10.0, 20.0])
    assert len(a.mac) == 2 and a.mac_mean > 0.99


def test_result_does_not_depend_on_the_pass_start_time_bit_for_bit():
    """Live passes start seconds into the stream; the estimate must equal the one at t0 = 0 exactly."""
    import dataclasses

    from bridge_monitor.pass_data import ns_to_seconds
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    p = simulate(load_scenario("intact")).pass_data
    later = dataclasses.replace(p, vehicles=tuple(
        dataclasses.replace(v, stamps=ns_to_seconds(np.round(v.stamps * 1e9).astype(np.int64) + 13_351_000_000))
        for v in p.vehicles
    ))
    a, b = estimate(p).to_dict(), estimate(later).to_dict()
    assert b["mac"] == a["mac"] and b["mode_shapes"] == a["mode_shapes"]
    assert b["window"]["t_a"] == pytest.approx(a["window"]["t_a"] + 13.351, abs=1e-9)
