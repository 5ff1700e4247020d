"""Unit and property tests of Steps 1-4, against analytical values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bridge_monitor.estimation.step1_forced_displacement import forced_displacement, newmark_displacement
from bridge_monitor.estimation.step2_roughness_cancellation import drift_operator, redistribute
from bridge_monitor.estimation.step3_fixed_points import (
    apply_operators,
    conversion_operators,
    fixed_points,
    lagrange_matrix,
    n_matrices,
)
from bridge_monitor.estimation.step4_mode_shapes import (
    correlation_degree,
    mac,
    mac_matrix,
    mode_shapes,
    normalise_columns,
    pair_modes,
)
from bridge_monitor.estimation.synchronisation import (
    crop_slice,
    exit_extension_needed,
    fit_crop,
    fit_positions,
    fit_slice,
    lattice_step,
)

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


# ---- Step 1 ---------------------------------------------------------------------------------
def test_newmark_is_exact_for_linear_acceleration_on_nonuniform_steps():
    # beta = 1/6 is the linear-acceleration method: z = t^3 (zddot = 6t, z(0) = zdot(0) = 0) is exact
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 3000))
    t -= t[0]
    z = newmark_displacement(6 * t, t)
    np.testing.assert_allclose(z, t**3, rtol=1e-9, atol=1e-15)


def test_newmark_converges_for_a_harmonic():
    t = np.arange(0, 3, 1e-3)
    w = 2 * np.pi * 1.5
    z = newmark_displacement(-(w**2) * np.sin(w * t), t)  # z = sin(wt) - w t (zdot(0) = 0 start)
    # second-order accurate: the phase error grows as (w dt)^2 w t / 24
    bound = (w * 1e-3) ** 2 * w * t[-1] / 12
    np.testing.assert_allclose(z, np.sin(w * t) - w * t, atol=bound)
    assert np.max(np.abs(z - (np.sin(w * t) - w * t))) > bound / 20  # not trivially exact


def test_forced_displacement_recovers_u_up_to_a_line():
    t = np.arange(0, 2, 1e-3)
    u = 0.002 * np.sin(2 * np.pi * 3 * t) + 1e-4 * t**2
    z = 0.01 * np.sin(2 * np.pi * 1.1 * t + 0.4)  # zdot(0) != 0, z(0) != 0
    zdd = -0.01 * (2 * np.pi * 1.1) ** 2 * np.sin(2 * np.pi * 1.1 * t + 0.4)
    g = 9.80665
    est = forced_displacement(t, zdd + g, 0.3 + z - u, g)
    e = est - u
    a = np.vstack([np.ones_like(t), t]).T
    resid = e - a @ np.linalg.lstsq(a, e, rcond=None)[0]
    assert np.max(np.abs(resid)) < 1e-7


# ---- synchronisation ------------------------------------------------------------------------
def test_lattice_step_of_floored_counts():
    x = 3.0 + np.cumsum(np.full(2000, 0.0098))
    assert lattice_step(np.floor(x / 0.001 + 1e-9) * 0.001) == pytest.approx(0.001)
    assert lattice_step(np.floor(x / 0.01 + 1e-9) * 0.01) == pytest.approx(0.01)
    assert lattice_step(x + 1e-4 * np.sin(x)) == 0.0


@pytest.mark.parametrize("res, method, bound", [(0.001, "feasible", 0.05), (0.01, "feasible", 0.05)])
def test_fit_positions_from_quantised_counts(res, method, bound):
    t = np.arange(0, 4, 1e-3)
    x = 5.0 + 10 * t + 10 * 0.02 / np.pi * (1 - np.cos(np.pi * t))  # +-2 % speed variation
    d = np.floor(x / res + 1e-9) * res
    fit, how = fit_positions(t, d, 0.1)
    assert how == method  # auto: set membership, least squares breaks the count intervals (varying speed)
    err = fit - x
    # well below the count step: the floor bias is removed and the quantisation averaged
    assert np.sqrt(np.mean(err**2)) < bound * res
    assert abs(np.mean(err)) < 0.1 * res
    if method == "feasible":
        lsq = fit_positions(t, d, 0.1, "lsq")[0] - x
        assert np.sqrt(np.mean(lsq**2)) > 3 * np.sqrt(np.mean(err**2))


def test_fit_positions_exact_for_continuous_counts():
    t = np.arange(0, 2, 1e-3)
    x = 1.0 + 10 * t + 0.1 * t**2
    fit, how = fit_positions(t, x, 0.1)
    assert how == "lsq"
    np.testing.assert_allclose(fit, x, atol=1e-9)


def test_exact_progression_stays_least_squares():
    # 1 mm counts, exactly 10 counts per sample: constant floor error, least squares is exact and fast
    t = np.arange(0, 2, 1e-3)
    x = 3.0 + 10 * t
    d = np.floor(x / 0.001 + 1e-9) * 0.001
    fit, how = fit_positions(t, d, 0.1)
    assert how == "lsq"
    np.testing.assert_allclose(fit, d, atol=1e-9)


@pytest.mark.parametrize("res, speed", [(0.001, 7.5), (0.01, 12.5), (0.01, 13.0)])
def test_constant_speed_dither_stays_least_squares(res, speed):
    # a periodic or well-mixed dither: least squares is consistent with every count interval, its error constant
    t = np.arange(0, 3, 1e-3)
    x = 3.0004 + speed * t
    d = np.floor(x / res + 1e-9) * res
    fit, how = fit_positions(t, d, 0.1)
    assert how == "lsq"
    err = fit - x
    assert np.std(err) < 0.01 * res and abs(np.mean(err)) < 0.5 * res


def test_fit_slice_widens_the_crop_by_the_extension():
    t = np.arange(0, 5, 1e-3)
    assert fit_slice(t, slice(1000, 3000), 0.5) == slice(500, 3500)
    assert fit_slice(t, slice(200, 4900), 0.5) == slice(0, 5000)  # clipped to the record
    assert fit_slice(t, slice(1000, 3000), 0.5, after=0.0) == slice(500, 3000)


@pytest.mark.parametrize("variation", [0.0, 0.02])
def test_fit_crop_uses_samples_after_the_crop_only_when_it_says_so(variation):
    """What lets the sync node close a window at the crop end: exit_extension_needed, which sees only samples up to
    the crop end, says whether fit_crop reads any later sample. Replacing every later count by nonsense must change
    nothing when it says no, and change the positions when it says yes (set membership over the 0.5 s after)."""
    t = np.arange(0, 6, 1e-3)
    x = 5.0 + 10 * t + 10 * variation / np.pi * (1 - np.cos(np.pi * t))
    d = np.floor(x / 0.001 + 1e-9) * 0.001
    sl = crop_slice(d, 20.0, 45.0)
    assert sl.stop < len(t) - 600  # there is a 0.5 s tail to read
    needed = exit_extension_needed(t, d, sl, 0.1)
    assert needed == bool(variation)
    fit, how = fit_crop(t, d, sl, 0.1)
    assert how == ("feasible" if variation else "lsq")
    assert np.sqrt(np.mean((fit - x[sl]) ** 2)) < 0.05 * 0.001
    other = d.copy()
    other[sl.stop:] = np.maximum.accumulate(d[sl.stop:] + 0.3 * np.sin(np.arange(len(t) - sl.stop)))  # still rising
    assert exit_extension_needed(t, other, sl, 0.1) == needed  # the decision does not see them
    refit, _ = fit_crop(t, other, sl, 0.1)
    assert np.array_equal(refit, fit) != needed


def test_crop_keeps_one_sample_beyond_each_end():
    d = np.arange(0, 10, 0.3)
    sl = crop_slice(d, 2.0, 5.0)
    assert d[sl][0] < 2.0 <= d[sl][1] and d[sl][-2] <= 5.0 < d[sl][-1]


# ---- Step 2 ---------------------------------------------------------------------------------
def test_redistribute_zeroes_the_ends():
    t = np.linspace(1.0, 4.0, 50)
    dy = np.sin(t) + 0.3 + 0.2 * t
    out = redistribute(dy, t, 1.0, 4.0, dy[0], dy[-1])
    assert out[0] == pytest.approx(0, abs=1e-12) and out[-1] == pytest.approx(0, abs=1e-12)


def test_vehicle_clock_drift_is_removed_exactly():
    # leader drift a + b t, follower drift c + e t_f with a varying lag: a leader-time line cannot remove it
    t = np.linspace(0, 3, 3001)
    tau = 0.1 * (1 + 0.02 * np.sin(np.pi * t))
    tf = t + tau
    drift = (1e-3 + 0.05 * t) - (2e-3 + 0.08 * tf)
    fit = (t < 0.1) | (t > 2.9)
    grid = ~fit
    op = drift_operator(t[grid], tf[grid], t[fit], tf[fit], 0.1, 2.9, "vehicle_clocks")
    np.testing.assert_allclose(op.remove(drift[grid], drift[fit]), 0.0, atol=1e-12)
    line = drift_operator(t[grid], tf[grid], t[fit], tf[fit], 0.1, 2.9, "leader_line")
    assert np.max(np.abs(line.remove(drift[grid], drift[fit]))) > 1e-5


# ---- Step 3 ---------------------------------------------------------------------------------
def test_lagrange_kronecker_property_eq14():
    nodes = np.array([0.0, 7.5, 15.0, 22.5, 30.0])
    np.testing.assert_allclose(lagrange_matrix(nodes, nodes), np.eye(5), atol=1e-14)


@given(arrays(float, (7, 3), elements=st.floats(0.0, 30.0)), st.booleans())
@settings(max_examples=60, deadline=None)
def test_rows_of_n_sum_to_one(moving, dummy):
    n = n_matrices(moving, fixed_points(30.0, 3), 30.0, dummy)
    np.testing.assert_allclose(n.sum(axis=-1), 1.0, atol=1e-9)


def test_conversion_is_exact_for_shapes_in_the_lagrange_space():
    # a shape that IS the degree-4 Lagrange interpolant through 0, x_hat, L (ends 0) is converted exactly
    rng = np.random.default_rng(2)
    fixed = fixed_points(30.0, 3)
    nodes = np.concatenate([[0.0], fixed, [30.0]])
    vals = np.array([0.0, 0.7, 1.0, -0.4, 0.0])
    m = 200
    lead = np.linspace(8.0, 22.0, m)
    moving = np.stack([lead, lead - 1.0, lead - 2.0], axis=1)
    q = rng.normal(size=m)
    dy = (lagrange_matrix(moving, nodes) @ vals).T * q  # (n_mov, m)
    ops, kappa = conversion_operators(moving, fixed, 30.0, True)
    d = apply_operators(ops, dy)
    np.testing.assert_allclose(d, np.outer(vals[1:-1], q), atol=1e-10)
    n = n_matrices(moving, fixed, 30.0, True)
    np.testing.assert_allclose(kappa, np.linalg.cond(n), rtol=1e-8)


def test_condition_number_of_the_paper_layout():
    # docs/measured_facts.md: three points 1 m apart converted to the quarter points: kappa ~ 360 at worst
    fixed = fixed_points(30.0, 3)
    lead = np.linspace(9.5, 22.5, 500)
    _, kappa = conversion_operators(np.stack([lead, lead - 1, lead - 2], 1), fixed, 30.0, True)
    assert 300 < kappa.max() < 420


# ---- Step 4 ---------------------------------------------------------------------------------
def test_normalisation_eq25():
    u = np.array([[0.2, -0.9], [-0.5, 0.1], [0.3, 0.4]])
    out = normalise_columns(u)
    np.testing.assert_allclose(out[:, 0], u[:, 0] / -0.5)
    np.testing.assert_allclose(out[:, 1], u[:, 1] / -0.9)
    assert np.all(np.max(np.abs(out), axis=0) == 1.0)


vec = arrays(float, 5, elements=st.floats(-10, 10, allow_nan=False)).filter(lambda v: np.linalg.norm(v) > 1e-3)


@given(vec, vec, st.floats(0.01, 100.0), st.sampled_from([-1.0, 1.0]))
@settings(max_examples=100, deadline=None)
def test_mac_bounds_and_invariance(a, b, scale, sign):
    m = mac(a, b)
    assert -1e-12 <= m <= 1 + 1e-12
    assert mac(sign * scale * a, b) == pytest.approx(m, rel=1e-9, abs=1e-12)
    assert mac(a, a) == pytest.approx(1.0)


def test_mac_of_sines_is_analytical():
    x = fixed_points(30.0, 3)
    s = np.sin(np.outer(x, [1, 2, 3]) * np.pi / 30)
    # sampled sines at the quarter points are orthogonal (discrete orthogonality)
    np.testing.assert_allclose(mac_matrix(s, s), np.eye(3), atol=1e-12)
    assert mac(s[:, 0], np.array([1.0, 1.0, 1.0])) == pytest.approx((1 + np.sqrt(2)) ** 2 / (3 * 2))


@given(st.permutations(range(60)))
@settings(max_examples=30, deadline=None)
def test_shapes_do_not_depend_on_column_order(perm):
    rng = np.random.default_rng(5)
    d = rng.normal(size=(3, 60)) * np.array([[3.0], [1.0], [0.3]])
    s1, sv1 = mode_shapes(d, 3)
    s2, sv2 = mode_shapes(d[:, perm], 3)
    np.testing.assert_allclose(s1, s2, atol=1e-9)
    np.testing.assert_allclose(sv1, sv2, rtol=1e-10)


def test_svd_recovers_orthogonal_shapes_from_uncorrelated_coordinates():
    x = fixed_points(30.0, 3)
    phi = np.sin(np.outer(x, [1, 2, 3]) * np.pi / 30)
    t = np.arange(0, 2, 1e-3)
    q = np.stack([a * np.sin(2 * np.pi * f * t) for a, f in ((1e-3, 4), (2e-4, 16), (5e-5, 36))])
    shapes, sv = mode_shapes(phi @ q, 3)
    assert np.all(np.diag(mac_matrix(shapes, phi)) > 0.9999)
    assert sv[0] > sv[1] > sv[2]


def test_best_pairing_undoes_a_swap():
    x = fixed_points(30.0, 3)
    phi = np.sin(np.outer(x, [1, 2, 3]) * np.pi / 30)
    est = phi[:, [1, 0, 2]]
    order = pair_modes(mac_matrix(est, phi), "best")
    np.testing.assert_array_equal(order, [1, 0, 2])
    np.testing.assert_array_equal(pair_modes(mac_matrix(est, phi), "index"), [0, 1, 2])


def test_correlation_degree_eq41():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(2, 200000))
    assert correlation_degree(np.stack([a, 3 * b])) == pytest.approx(0.0, abs=1e-3)
    rho = 0.6
    c = rho * a + np.sqrt(1 - rho**2) * b
    # bivariate: F = log(s1^2 s2^2) - log(s1^2 s2^2 (1 - rho^2)) = -log(1 - rho^2)
    assert correlation_degree(np.stack([a, c])) == pytest.approx(-np.log(1 - rho**2), abs=5e-3)
    assert correlation_degree(np.stack([a, 2 * a])) == float("inf")


def test_set_membership_fit_falls_back_and_says_so():
    t = np.arange(0, 2, 1e-3)
    x = 5.0 + 10 * t + 10 * 0.02 / np.pi * (1 - np.cos(np.pi * t))
    d = np.floor(x / 0.01 + 1e-9) * 0.01
    d[1000:] += 0.2  # a 20 cm count glitch within one sample: no smooth motion fits the intervals
    fit, how = fit_positions(t, d, 0.1)
    assert how == "lsq (feasible fit failed)"
    assert np.all(np.isfinite(fit))
