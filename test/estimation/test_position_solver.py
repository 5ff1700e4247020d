"""The set-membership position fit's tail (position_tail_s) and its active-set LP solver (position_solver)."""

import numpy as np
import pytest

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.estimation import synchronisation as sync
from bridge_monitor.msgs.sensors import sensor_stream
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.sync.config import AssemblerConfig
from bridge_monitor.sync.passes import PassAssembler


def _counts(q=1e-3, v=10.0, amplitude=0.02, seconds=4.0, rate=1000.0):
    """Stamps [s], floored tire counts [m] and the true positions [m] of a speed v (1 + a sin(2 pi t / 2 s))."""
    t = np.arange(round(seconds * rate)) / rate
    x = v * t - v * amplitude * 2.0 / (2 * np.pi) * (np.cos(2 * np.pi * t / 2.0) - 1.0) + 0.37e-3
    return t, np.floor(x / q) * q, x


@pytest.mark.parametrize("solver", ["active_set", "warm"])
def test_active_set_reaches_the_full_lps_optimum_inside_every_interval(solver):
    t, d, x_true = _counts()
    full, how_full = sync.fit_positions(t, d, 0.1, "feasible", "full")
    fast, how_fast = sync.fit_positions(t, d, 0.1, "feasible", solver)
    assert how_full == how_fast == "feasible"
    # both are optima of one LP: the same spline wherever the optimum is unique (here, to far below a count)
    assert np.max(np.abs(fast - full)) < 1e-9
    # and both follow the truth to within a count
    assert np.max(np.abs(fast - x_true)) < 1e-3


@pytest.mark.parametrize("solver", ["active_set", "warm"])
def test_active_set_loop_falls_back_to_none_for_infeasible_counts(solver):
    t, d, _ = _counts(seconds=2.0)
    d = d.copy()
    d[1000:] += 0.05  # a 5 cm jump within 1 ms: no smooth spline fits inside every interval
    j, w, n_coef = sync._uniform_cubic_basis(t, 0.1)
    assert sync._feasible_positions(t, d, 1e-3, j, w, n_coef, start=d, solver=solver) is None


def test_warm_loop_solves_the_whole_lp_when_its_rounds_run_out(monkeypatch):
    """One round (every later violation would need another): the loop ends in the full LP, the same spline."""
    t, d, _ = _counts()
    full, _ = sync.fit_positions(t, d, 0.1, "feasible", "full")
    monkeypatch.setattr(sync, "ACTIVE_SET_ROUNDS", 0)
    warm, how = sync.fit_positions(t, d, 0.1, "feasible", "warm")
    assert how == "feasible" and np.array_equal(warm, full)


def test_unknown_solver_is_refused():
    t, d, _ = _counts(seconds=1.0)
    with pytest.raises(ValueError, match="unknown position solver 'simplex'"):
        sync.fit_positions(t, d, 0.1, "feasible", "simplex")


def test_tail_zero_uses_no_sample_after_the_crop():
    t, d, _ = _counts()
    sl = slice(1000, 3000)
    changed = d.copy()
    changed[3000:] += 0.004  # anything after the crop
    ref, how = sync.fit_crop(t, d, sl, 0.1, "feasible", tail=0.0)
    other, _ = sync.fit_crop(t, changed, sl, 0.1, "feasible", tail=0.0)
    assert how == "feasible" and np.array_equal(ref, other)
    with_tail, _ = sync.fit_crop(t, changed, sl, 0.1, "feasible")
    assert not np.array_equal(ref, with_tail)  # the default tail reads them
    assert sync.exit_extension_needed(t, d, sl, 0.1, "feasible")
    assert not sync.exit_extension_needed(t, d, sl, 0.1, "feasible", tail=0.0)


@pytest.mark.parametrize(("field", "value", "words"), [
    ("position_tail_s", -0.1, "must be >= 0 s"),
    ("position_solver", "simplex", "must be one of full, active_set, warm"),
])
def test_bad_values_name_the_key_in_one_line(field, value, words):
    with pytest.raises(InputError, match=f"^estimation config: {field} {words}") as info:
        EstimatorConfig(**{field: value})
    assert "\n" not in str(info.value)


def test_sync_core_closes_the_window_at_the_crop_end_with_no_tail():
    """With position_tail_s 0 the sync core emits a varying-speed pass at the crop end (bridge end + margin),
    not 0.5 s later, and the estimate of what it emits equals the estimate of the whole record."""
    pd = simulate(load_scenario(None, ["convoy.speed_variation.amplitude=0.02"])).pass_data
    waits = {}
    for tail in (0.5, 0.0):
        config = EstimatorConfig(position_tail_s=tail, position_solver="active_set")
        asm = PassAssembler(AssemblerConfig(len(pd.vehicles), pd.bridge_start, pd.bridge_length,
                                            estimator_config=config))
        done, outcomes = None, []
        for message in sensor_stream(pd, clock=False):
            outcomes += asm.feed([message])
            if done is None and outcomes:
                done = message[0]
        (outcome,) = outcomes
        last = pd.vehicles[-1]
        k = int(np.searchsorted(last.distance, pd.bridge_end + config.integration_margin_m, side="right"))
        waits[tail] = (done - round(float(last.stamps[k]) * 1e9)) / 1e9  # after the last vehicle's crop end
        assert estimate(outcome.pass_data, config).mac == estimate(pd, config).mac
    assert waits[0.0] < 0.005
    assert 0.49 < waits[0.5] < 0.52


def test_warm_without_highspy_is_refused_in_one_line(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "highspy" else real(name, *a))
    with pytest.raises(InputError, match=r"^estimation config: position_solver 'warm' needs the highspy package"):
        EstimatorConfig(position_solver="warm")
    assert EstimatorConfig(position_solver="full").position_solver == "full"
