"""Steps 1-4 on the vehicle-bridge interaction simulator (sensor outputs only), checked against its ground truth
and the paper's and our FE's exact MACs. Simulations are shared per session (conftest ``sim``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from bridge_monitor.estimation import Estimator, EstimatorConfig, assess_d, estimate, mac_matrix, sine_baseline
from bridge_monitor.estimation.step3_fixed_points import fixed_points
from bridge_monitor.simulation.sensors import add_noise

PROFILES = [f"{g}{i}" for g in ("EG", "GD", "ST") for i in (1, 2, 3)]


def ideal_d(res):
    """D of Eq. 28 from ground truth: mode shapes at the fixed points times q(t_k) - q(t_k + tau), with the
    paper's window (last moving point at x_hat_1 .. first vehicle at x_hat_n) from the true positions."""
    tr, p = res.truth, res.pass_data
    n_mov = p.vehicle_count - 1
    fixed = fixed_points(p.bridge_length, n_mov)
    x = tr.position - p.bridge_start
    t_a = np.interp(fixed[0], x[n_mov - 1], tr.times)
    t_b = np.interp(fixed[-1], x[0], tr.times)
    grid = tr.times[(tr.times >= t_a) & (tr.times <= t_b)]
    tau = np.interp(15.0, x[1], tr.times) - np.interp(15.0, x[0], tr.times)
    q = CubicSpline(tr.times, tr.modal, axis=0)
    return res.modes.shapes(fixed) @ (q(grid) - q(grid + tau)).T, fixed


# exact: the true mode shapes 1-3 at the quarter points against sines (300 Hermite elements: 0.9386)
# Step 4 from ideal D: the SVD returns ORTHOGONAL vectors, and the fixed-pinned shapes sampled at three points
# are not orthogonal, so even ideal data gives a little less than the exact 0.9386 (0.928 measured).
@pytest.mark.parametrize("name, exact, low, high", [("intact", 1.0, 0.999, 1.0), ("support_fixed", 0.9386, 0.92, 0.94)])
def test_step4_alone_on_ideal_fixed_point_differences(sim, name, exact, low, high):
    res = sim(name)
    d, fixed = ideal_d(res)
    base = sine_baseline(fixed, 30.0)
    shapes = res.modes.shapes(fixed)[:, :3]
    assert np.mean(np.diag(mac_matrix(shapes, base.shapes))) == pytest.approx(exact, abs=1e-3)
    a = assess_d(d, base, EstimatorConfig())
    assert low < a.mac_mean <= high, a.mac_mean


@pytest.mark.parametrize("speed", [10.0, 13.0])  # 13 m/s: spacing / (v dt) = 76.9, not a whole number
def test_step2_equals_the_true_displacement_difference(sim, speed):
    res = sim("intact", f"convoy.speed={speed}")
    tr, p = res.truth, res.pass_data
    inter = Estimator().intermediates(p)
    q = CubicSpline(tr.times, tr.modal, axis=0)
    x = tr.position - p.bridge_start
    for i in range(inter.moving.shape[1]):
        xi = np.interp(inter.grid, tr.times, x[i])  # true leader position
        tf = np.interp(xi, x[i + 1], tr.times)  # when the follower is there
        true = np.sum(res.modes.shapes(xi) * (q(inter.grid) - q(tf)), axis=1)
        rel = np.linalg.norm(inter.dy[i] - true) / np.linalg.norm(true)
        assert rel < 0.01, (i, rel)


@pytest.fixture(scope="module")
def default_macs(sim):
    return {name: estimate(sim(name).pass_data) for name in ("intact", "stiffness_loss", "support_fixed")}


def test_default_scenario_noise_free(default_macs):
    intact = default_macs["intact"].mac_mean
    print({k: round(v.mac_mean, 4) for k, v in default_macs.items()})
    assert intact >= 0.995
    assert abs(default_macs["stiffness_loss"].mac_mean - intact) <= 0.005
    assert default_macs["support_fixed"].mac_mean <= intact - 0.02
    assert default_macs["intact"].state == "consistent" and default_macs["support_fixed"].state == "deviates"
    # Eq. 40 for the paper's layout (docs/measured_facts.md: ~360)
    assert 300 < default_macs["intact"].condition_number["max"] < 420


def test_nine_profiles(sim, capsys):
    rows = []
    for prof in PROFILES:
        i = estimate(sim("intact", f"road.profile={prof}").pass_data)
        f = estimate(sim("support_fixed", f"road.profile={prof}").pass_data)
        rows.append((prof, i.mac_mean, f.mac_mean, i.correlation_degree, f.correlation_degree))
    with capsys.disabled():
        print("\nprofile  intact  support_fixed  F_intact  F_support_fixed")
        for r in rows:
            print(f"{r[0]:7s}  {r[1]:.4f}  {r[2]:.4f}         {r[3]:.3f}     {r[4]:.3f}")
    intact = np.mean([r[1] for r in rows])
    fixed = np.mean([r[2] for r in rows])
    print(f"mean     {intact:.4f}  {fixed:.4f}")
    assert intact > fixed


def test_roughness_cancels(sim):
    eg = estimate(sim("intact", "road.profile=EG1").pass_data).mac_mean
    st = estimate(sim("intact", "road.profile=ST1").pass_data).mac_mean
    assert abs(eg - st) <= 0.02, (eg, st)


@pytest.fixture(scope="module")
def ideal_sync(sim):
    """Reference: continuous-looking counts (1 um) so that positions are essentially exact."""
    return estimate(sim("intact", "sensors.odometry_resolution=0.000001").pass_data).mac_mean


@pytest.mark.parametrize(
    "overrides",
    [("sensors.odometry_resolution=0.01",), ("convoy.speed_variation.amplitude=0.02",)],
    ids=["counts_1cm", "speed_variation_2pc"],
)
def test_robust_sync_each_effect(sim, ideal_sync, overrides):
    a = estimate(sim("intact", *overrides).pass_data)
    assert abs(a.mac_mean - ideal_sync) <= 0.01, (a.mac_mean, ideal_sync)


def test_robust_sync_combined(sim, ideal_sync):
    # the case: default scenario, 1 cm counts and +-2 % speed variation (set-membership position fit).
    # It passes (0.9980 vs 0.9981), but by chance: the positions are still ~0.1 mm off in the Step-2 difference,
    # and the neighbouring cases below fail (docs/estimation.md, information limit).
    a = estimate(sim("intact", "sensors.odometry_resolution=0.01", "convoy.speed_variation.amplitude=0.02").pass_data)
    assert a.window["position_fit"] == ["feasible"] * 4
    assert abs(a.mac_mean - ideal_sync) <= 0.01, (a.mac_mean, ideal_sync)


COARSE_SET = ["road.profile=GD1", "road.profile=ST1", "road.profile=EG2", "convoy.speed=12", "convoy.speed=13",
              "convoy.speed_variation.period=3.0"]


@pytest.mark.xfail(strict=True, reason="1 cm counts with +-2 % speed: the counts do not determine the Step-2 position "
                   "difference to the ~0.01 mm roughness cancellation needs (0.3-9 mm feasible width, "
                   "docs/estimation.md); 4 of these 6 cases are off by 0.016-0.096")
def test_robust_sync_coarse_counts_over_a_set(sim):
    off = {}
    for extra in COARSE_SET:
        a = estimate(sim("intact", "sensors.odometry_resolution=0.01", "convoy.speed_variation.amplitude=0.02",
                         extra).pass_data).mac_mean
        ref = estimate(sim("intact", "sensors.odometry_resolution=0.000001", "convoy.speed_variation.amplitude=0.02",
                           extra).pass_data).mac_mean
        off[extra] = a - ref
    assert all(abs(v) <= 0.01 for v in off.values()), off


def step2_position_mismatch(res, prepared):
    """rms over the leader samples used by Step 2 and Eq. 7 (x in [-1 m, L + 1 m]) of e_f(s) - e_l(t), e = true -
    estimated position and s the follower's time at the leader's estimated position: what roughness sees."""
    tr, p = res.truth, res.pass_data
    err = [np.interp(v.t + prepared.ref_s, tr.times, tr.position[i]) - p.bridge_start - v.x  # v.t is relative
           for i, v in enumerate(prepared.vehicles)]
    out = []
    for i in range(len(prepared.vehicles) - 1):
        lead, foll = prepared.vehicles[i], prepared.vehicles[i + 1]
        sel = (lead.x >= -1.0) & (lead.x <= prepared.length + 1.0) & (lead.x >= foll.x[0]) & (lead.x <= foll.x[-1])
        s = np.interp(lead.x[sel], foll.x, foll.t)
        out.append(np.interp(s, foll.t, err[i + 1]) - err[i][sel])
    return float(np.sqrt(np.mean(np.concatenate(out) ** 2)))


# 1 mm counts with +-2 % speed: where v dt is near a whole number of counts (12 m/s: 12 counts per sample) least
# squares plus one floor bias was up to 0.7 mm locally wrong (MAC 0.749 against 0.994 at 12 m/s; deviations 0.245,
# 0.038, 0.007, 0.029 for these four). The set-membership fit: 0.0097, 0.0001, 0.0001, 0.0015, Step-2 position
# mismatch 0.013, 0.013, 0.014, 0.008 mm (least squares 0.085, 0.056, 0.098, 0.097 mm). The MAC is chaotic at this
# level (kappa ~ 360), hence the margin.
@pytest.mark.parametrize("extra", ["convoy.speed=12", "convoy.speed=13", "road.profile=ST1",
                                   "convoy.speed_variation.period=3.0"])
def test_robust_sync_fine_counts_varying_speed(sim, extra):
    res = sim("intact", "convoy.speed_variation.amplitude=0.02", extra)
    est = Estimator()
    prepared = est.prepare(res.pass_data)
    assert prepared.window["position_fit"] == ["feasible"] * 4
    assert step2_position_mismatch(res, prepared) < 0.02e-3
    a = est.run(res.pass_data).mac_mean
    ref = estimate(sim("intact", "sensors.odometry_resolution=0.000001", "convoy.speed_variation.amplitude=0.02",
                       extra).pass_data).mac_mean
    assert abs(a - ref) <= 0.015, (a, ref)


@pytest.mark.parametrize("extra", ["road.profile=ST1", "convoy.speed=12", "convoy.speed_variation.period=3.0"])
def test_set_membership_positions_beat_least_squares_on_coarse_counts(sim, extra):
    p = sim("intact", "sensors.odometry_resolution=0.01", "convoy.speed_variation.amplitude=0.02", extra).pass_data
    auto = estimate(p).mac_mean
    lsq = estimate(p, EstimatorConfig(position_method="lsq")).mac_mean
    assert auto > lsq, (auto, lsq)


def test_noisy_realisations_reuse_the_prepared_pass(sim):
    clean = sim("intact").pass_data
    est = Estimator()
    est.prepare(clean)
    for seed in (1, 2):
        noisy = add_noise(clean, 0.01, seed)
        assert est.run(noisy).to_dict() == estimate(noisy).to_dict()


def test_best_pairing_never_lowers_the_mac(sim):
    p = sim("intact", "convoy.monitoring.count=6").pass_data
    a = estimate(p, EstimatorConfig(pairing="index"))
    b = estimate(p, EstimatorConfig(pairing="best"))
    assert b.mac_mean >= a.mac_mean - 1e-12
    assert sorted(b.pairing) == list(range(1, 6))
