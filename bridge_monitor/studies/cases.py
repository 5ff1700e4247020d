"""The physics behind every study case: simulate a pass, estimate, and compare with the ground truth.

Case functions take JSON-able keyword arguments and return a list of row dicts; they are
run by bridge_monitor.studies.runner in worker processes.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from bridge_monitor import memo
from bridge_monitor.errors import InputError


def sine_shapes(x: np.ndarray, length: float, n_modes: int) -> np.ndarray:
    """The intact simply supported baseline: sin(l*pi*x/L), (len(x), n_modes)."""
    return np.sin(np.outer(x, np.arange(1, n_modes + 1)) * np.pi / length)


def _window(assessment: dict) -> tuple[float, float]:
    """The estimator's time window [t_a, t_b] (s, on the pass's clock)."""
    w = assessment.get("window") or {}
    if "t_a" not in w or "t_b" not in w:
        raise InputError("the assessment reports no time window (window.t_a, window.t_b)")
    return float(w["t_a"]), float(w["t_b"])


def modal_difference(truth, t_a: float, t_b: float, n_modes: int) -> np.ndarray:
    """Eq. 11 from the ground truth: q_l(t_k) - q_l(t_k + tau), k over [t_a, t_b], (n_modes, m).

    tau is taken from the positions (vehicle 2 reaching vehicle 1's position), not from the
    nominal speed, so it is exact for any spacing and speed.
    """
    t, q, pos = truth.times, truth.modal[:, :n_modes], truth.position
    k = (t >= t_a) & (t <= t_b)
    t_follow = np.interp(pos[0, k], pos[1], t)  # time vehicle 2 is where vehicle 1 is at t_k
    q_later = np.stack([np.interp(t_follow, t, q[:, i]) for i in range(n_modes)], axis=1)
    return (q[k] - q_later).T


def _exact(res, positions: np.ndarray, length: float, n_modes: int) -> list[float]:
    """Per-mode MAC of the FE mode shapes at the fixed points against sines (the paper's 'exact' MAC)."""
    from bridge_monitor.estimation import mac

    phi = np.asarray(res.modes.shapes(positions))[:, :n_modes]
    base = sine_shapes(positions, length, n_modes)
    return [mac(phi[:, i], base[:, i]) for i in range(n_modes)]


def _assessment_fields(d: dict) -> dict:
    cond = d.get("condition_number") or {}
    row = {
        "valid": bool(d.get("valid", False)),
        "reason": d.get("reason") or "",
        "mac_mean": d.get("mac_mean"),
        "condition_max": cond.get("max"),
        "condition_median": cond.get("median"),
        "mac": list(d.get("mac") or []),
        "singular_values": list(d.get("singular_values") or []),
    }
    return row


def pass_case(scenario: str, overrides: list[str]) -> list[dict]:
    """One noise-free pass: the estimate, the exact MAC at the fixed points and F of the true coordinates.

    Also the averaged MAC with modes paired by best MAC (``mac_mean_best``), since with 5-6 vehicles
    the singular-value order can differ from the mode order (docs/measured_facts.md); ``mac_mean`` is the
    paper's l-with-l.
    """
    from bridge_monitor.estimation import correlation_degree, estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    sc = load_scenario(scenario, overrides=list(overrides))
    res = simulate(sc)
    config = sc.estimator_config()  # the scenario's estimation: section (defaults without one)
    d = estimate(res.pass_data, config).to_dict()
    row = _assessment_fields(d)
    if not row["valid"]:
        return [row]
    best = estimate(res.pass_data, dataclasses.replace(config, pairing="best")).to_dict()
    positions = np.asarray(d["positions_m"], dtype=float)
    n_modes = len(row["mac"])
    length = float(res.pass_data.bridge_length)
    exact = _exact(res, positions, length, n_modes)
    t_a, t_b = _window(d)
    row.update(
        mac_mean_best=best.get("mac_mean"),
        exact_mac_mean=float(np.mean(exact)),
        exact_mac=exact,
        F=correlation_degree(modal_difference(res.truth, t_a, t_b, n_modes)),
        window_s=[t_a, t_b],
        bridge_length=length,
        positions_m=positions.tolist(),
        mode_shapes=d["mode_shapes"],
    )
    return [row]


def noise_case(scenario: str, overrides: list[str], level: float, seed0: int, count: int) -> list[dict]:
    """``count`` noisy realisations of one fixed noise-free pass: seeds seed0 .. seed0+count-1.

    The noise is added to the simulated sensor outputs (Step 1's input), as in the paper's Sec. 3.2.3.
    The estimator's noise-independent work (positions, window, N(t_k)^-1) is done once per pass.
    """
    from bridge_monitor.estimation import methods
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario
    from bridge_monitor.simulation.sensors import add_noise

    if count < 1:
        raise InputError(f"noise_case needs count >= 1, got {count}")
    sc = load_scenario(scenario, overrides=list(overrides))
    base = simulate(sc).pass_data
    estimator = methods.create(sc.estimator_config())
    rows = []
    for seed in range(seed0, seed0 + count):
        r = _assessment_fields(estimator.run(add_noise(base, level=level, seed=seed)).to_dict())
        del r["singular_values"]
        rows.append({"seed": seed, **r})
    return rows


def detection_case(scenario: str | dict, overrides: list[str], method: str, seed0: int, count: int) -> list[dict]:
    """``count`` passes of one fixed noise-free pass with the scenario's sensor noise drawn from seeds
    seed0 .. seed0+count-1 (``SimulationResult.pass_for_seed``), estimated by ``method``.

    Rows keep the estimated mode shapes, so that the analysis can compare them with a baseline learned
    from other (healthy) passes after the fact: Step 4's shapes do not depend on the baseline. The cases
    of one pass and seeds with different methods share its simulation and position fits when they run
    as one task (``Case.share``, ``memo.sharing``).
    """
    from bridge_monitor.estimation import methods
    from bridge_monitor.simulation.scenario import load_scenario

    if count < 1:
        raise InputError(f"detection_case needs count >= 1, got {count}")
    sc = load_scenario(scenario, overrides=list(overrides))
    res = simulated(sc)
    estimator = methods.create(dataclasses.replace(sc.estimator_config(), method=method))
    length = res.pass_data.bridge_length
    return [_shapes_row(seed, estimator.run(res.pass_for_seed(seed)).to_dict(), length)
            for seed in range(seed0, seed0 + count)]


def simulated(sc):
    """``simulate(sc)``, once per scenario content inside ``memo.sharing()``.

    Parameters
    ----------
    sc : Scenario

    Returns
    -------
    SimulationResult
    """
    from bridge_monitor.simulation import simulate

    key = memo.digest("simulate", json.dumps(sc.to_dict(), sort_keys=True, default=repr))
    return memo.recall(key, lambda: simulate(sc))


def _shapes_row(seed: int, d: dict, bridge_length: float) -> dict:
    """A pass's row for a learned baseline after the fact: validity, MAC, mode shapes, positions."""
    return {"seed": seed, "valid": bool(d["valid"]), "reason": d.get("reason") or "",
            "mac_mean": d.get("mac_mean"), "mode_shapes": d.get("mode_shapes") or [],
            "positions_m": d.get("positions_m") or [], "bridge_length": bridge_length,
            "condition_max": (d.get("condition_number") or {}).get("max"),
            "frequencies_hz": d.get("frequencies_hz") or []}


# -- the field study (studies/field.py) ----------------------------------------------------------------
#: Wavenumber bins of the spectra [cycles/m], log-spaced; the bridge's Step-2 signal lies below ~0.2.
SPECTRUM_EDGES = np.geomspace(1 / 40, 20.0, 37)
SPECTRUM_STEP = 0.01  # position grid of the Step-2 differences [m]


def _spectrum(values: np.ndarray) -> np.ndarray:
    """Hann-windowed periodogram of a position series, averaged into SPECTRUM_EDGES' bins [m^2 / (1/m)]."""
    from scipy.signal import periodogram

    k, psd = periodogram(values, fs=1 / SPECTRUM_STEP, window="hann", nfft=1 << 15)
    idx = np.digitize(k, SPECTRUM_EDGES) - 1
    return np.array([psd[idx == b].mean() if np.any(idx == b) else np.nan for b in range(len(SPECTRUM_EDGES) - 1)])


def step2_series(result) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """Step 2 over the bridge from the ground truth, per consecutive pair: its residual roughness and signal.

    Each vehicle's true forced displacement u = w + r (Eq. 4) and deflection w are taken at its *measured*
    odometry position over the bridge; Step 2 subtracts consecutive vehicles at the same position. The
    bridge's part is the difference of the w; the residual is what remains of the roughness.

    Parameters
    ----------
    result : SimulationResult
        One simulated pass (its ``pass_data`` odometry and ``truth``).

    Returns
    -------
    x : ndarray, shape (n,)
        Route positions over the bridge, SPECTRUM_STEP apart [m].
    residual, signal : list of ndarray, shape (n,), one per consecutive pair
        [m].
    """
    pd, truth = result.pass_data, result.truth
    x = np.arange(pd.bridge_start, pd.bridge_start + pd.bridge_length, SPECTRUM_STEP)
    u, w = [], []
    for i, v in enumerate(pd.vehicles):
        dist, first = np.unique(v.distance, return_index=True)  # odometry counts: the time each is reached
        u.append(np.interp(x, dist, truth.forced_displacement[i, first]))
        w.append(np.interp(x, dist, truth.deflection[i, first]))
    signal = [w[i] - w[i + 1] for i in range(len(u) - 1)]
    return x, [u[i] - u[i + 1] - signal[i] for i in range(len(u) - 1)], signal


def step2_spectra(result) -> tuple[np.ndarray, np.ndarray]:
    """Step 2's residual roughness and bridge signal spectra of one pass (``step2_series``), mean over
    consecutive vehicles.

    Returns
    -------
    residual, signal : ndarray, shape (len(SPECTRUM_EDGES) - 1,)
        One-sided PSDs [m^2 m] per wavenumber bin.
    """
    _, residual, signal = step2_series(result)
    return (np.mean([_spectrum(r) for r in residual], axis=0), np.mean([_spectrum(s) for s in signal], axis=0))


def field_case(scenario: str, overrides: list[str], seed0: int, count: int, spectra: int = 0,
               only: list[str] | None = None) -> list[dict]:
    """Passes of seeds seed0 .. seed0+count-1, each simulated once (``result_for_seed``) and estimated by
    every method (or the methods ``only`` names); one row per (pass, method), with the pass's drawn
    conditions. The first ``spectra`` passes also carry their Step-2 spectra (``step2_spectra``) in the
    first method's row.
    """
    from bridge_monitor.estimation import methods
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    if count < 1:
        raise InputError(f"field_case needs count >= 1, got {count}")
    sc = load_scenario(scenario, overrides=list(overrides))
    res = simulate(sc.with_overrides({"sensors.noise_seed": seed0}))
    estimators = {m: methods.create(dataclasses.replace(sc.estimator_config(), method=m))
                  for m in (only or methods.names())}
    rows = []
    for k, seed in enumerate(range(seed0, seed0 + count)):
        with memo.sharing():  # the methods of one pass fit its positions once (called alone: kept for that pass;
            # in the study runner the task's own sharing() keeps everything until the case ends)
            rows += _field_rows(seed, res.result_for_seed(seed), estimators, k < spectra)
    return rows


def _field_rows(seed: int, one, estimators: dict, spectra: bool) -> list[dict]:
    """field_case's rows of one pass ``one`` (a SimulationResult): one per method of ``estimators``."""
    rows = []
    cond = one.conditions.to_dict() if one.conditions is not None else {}
    extra = {}
    if spectra:
        residual, signal = step2_spectra(one)
        extra = {"spectrum_residual": residual.tolist(), "spectrum_signal": signal.tolist()}
    for m, est in estimators.items():
        row = _shapes_row(seed, est.run(one.pass_data).to_dict(), one.pass_data.bridge_length)
        rows.append({"method": m, **row, "speed": cond.get("speed"), "temperature": cond.get("temperature"),
                     "truck_masses": cond.get("truck_masses"), **extra})
        extra = {}
    return rows
