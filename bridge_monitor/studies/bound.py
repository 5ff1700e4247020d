"""The detection bound of ``studies.detection_bound`` for a scenario, and the simulations that check it.

``scenario_bound`` takes the Step-2 signal per mode band and both states' noise-free shapes from the
simulator (lateral offsets and texture off: the bridge's part does not depend on them), the road model from
the scenario's keys, and returns a ``Bound``. ``band_powers`` measures residual and signal per band on a
simulated pass's truth, for the checks of the formula.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from bridge_monitor.simulation.surface import coherence_model, line_variance_factor
from bridge_monitor.studies.cases import SPECTRUM_STEP, step2_series
from bridge_monitor.studies.detection_bound import LAW, Bound, DetectabilityLaw, RoadModel
from bridge_monitor.studies.detection_bound import modal_bands as _modal_bands

#: Keys set to 0 for the bridge's own Step-2 signal and the noise-free shapes.
QUIET = ("convoy.monitoring.lateral.offset=0", "convoy.monitoring.lateral.wander=0", "sensors.laser.texture.rms=0",
         "passes.speed_spread=0", "passes.truck_mass_spread=0", "passes.truck_axle_spread=0",
         "passes.temperature.spread=0", "sensors.noise=0", "sensors.accelerometer.noise_density=0",
         "sensors.accelerometer.bias=0", "sensors.accelerometer.bias_drift=0", "sensors.laser.noise=0",
         "sensors.laser.dropout=0", "sensors.laser.resolution=0", "sensors.odometry.wheel_circumference_error=0",
         "sensors.odometry.scale_drift=0", "sensors.odometry.slip=0", "convoy.speed_variation.amplitude=0")


def road_model(scenario) -> RoadModel:
    """The ``RoadModel`` of a scenario: its profile's grade, ``road.surface.*``, ``sensors.laser.*``."""
    from bridge_monitor.errors import InputError
    from bridge_monitor.simulation.road import profile_parameters

    params = profile_parameters(scenario["road.profile"])
    if params is None:
        raise InputError(f"road.profile: the bound needs a spectral road (a grade), got {scenario['road.profile']!r}")
    width = scenario["sensors.laser.line_width"]
    length = scenario["sensors.laser.texture.correlation_length"]
    texture = scenario["sensors.laser.texture.rms"] * np.sqrt(line_variance_factor(width, length))
    return RoadModel(*params[:3], coherence_model(scenario), width, float(texture), length)


def band_powers(result, bands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Measured Step-2 residual and signal variance per band of one pass, per consecutive pair.

    The Hann-windowed periodogram of each series over the span, integrated over each band.

    Parameters
    ----------
    result : SimulationResult
    bands : ndarray, shape (n_bands, 2)
        [cycle/m].

    Returns
    -------
    residual, signal : ndarray, shape (n_pairs, n_bands)
        [m^2].
    """
    from scipy.signal import periodogram

    _, residual, signal = step2_series(result)

    def power(series):
        k, p = periodogram(series, fs=1 / SPECTRUM_STEP, window="hann", nfft=1 << 15)
        dk = k[1] - k[0]
        return [float(np.sum(p[(k >= lo) & (k < hi)]) * dk) for lo, hi in bands]

    return np.array([power(r) for r in residual]), np.array([power(s) for s in signal])


def modal_bands(result, n_modes: int = 3) -> np.ndarray:
    """The first ``n_modes`` mode bands [cycle/m] of a simulated pass (its bridge's f_l, its convoy's speed)."""
    f = result.modes.frequencies_hz[: n_modes + 1]
    return _modal_bands(f, result.scenario["convoy.speed"])[:n_modes]


def scenario_bound(scenario: str, overrides: list[str] | tuple[str, ...] = (), method: str = "robust",
                   law: DetectabilityLaw | None = None) -> Bound:
    """The bound of a scenario's bridge, convoy, road and sensors against a seized left support.

    Parameters
    ----------
    scenario : str
        Scenario name or file (simulated intact, noise-free, without lateral offsets, for the Step-2 signal).
    overrides : sequence of str
        ``key=value`` overrides.
    method : str
        Estimation method whose ``LAW`` applies (robust's for a method without one).
    law : DetectabilityLaw, optional
        Instead of ``LAW[method]``.

    Returns
    -------
    Bound
    """
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    intact = simulate(load_scenario(scenario, list(overrides) + list(QUIET) + ["bridge.damage=[]"]))
    bands = modal_bands(intact, 3)
    _, signal = band_powers(intact, bands)
    road = road_model(load_scenario(scenario, list(overrides)))
    return Bound(bands, np.sqrt(signal.mean(axis=0)), road, law or LAW.get(method, LAW["robust"]))


# -- checking the bound against simulated passes (docs/field.md, "What convoy it takes") ----------------
SEEDS = {"train": 7_100_000, "intact": 7_200_000, "support_fixed": 7_300_000}
CHUNK = 10


def lateral_overrides(sigma: float, extra=()) -> list[str]:
    """The field study's lateral-offset effect at sigma [m]: the paper's convoy, ideal sensors, isotropic road
    (and ``extra`` overrides)."""
    from bridge_monitor.studies.detection import PAPER

    return [*PAPER.overrides(), f"convoy.monitoring.lateral.offset={sigma:g}", "road.surface.coherence=isotropic",
            *extra]


def simulated_cases(sigmas, counts: tuple[int, int, int], only: list[str] | None = None, extra=(),
                    seed_offset: int = 0):
    """``field_case`` cases per sigma and role; ``counts``: (train, intact, support_fixed); ``only``: the
    methods (None: every one); ``seed_offset``: added to every role's first seed (another set of passes:
    disjoint from the default one while the counts stay below the offset)."""
    from bridge_monitor.studies.cases import field_case
    from bridge_monitor.studies.runner import Case

    out = []
    for sigma in sigmas:
        for (role, scenario), n in zip((("train", "intact"), ("intact", "intact"), ("support_fixed", "support_fixed")),
                                       counts, strict=True):
            for start in range(0, n, CHUNK):
                params = {"scenario": scenario, "overrides": lateral_overrides(sigma, extra),
                          "seed0": SEEDS[role] + seed_offset + start, "count": min(CHUNK, n - start),
                          **({"only": list(only)} if only else {})}
                name = f"{sigma:g}{''.join(extra)}/{role}/from={seed_offset + start}"
                out.append(Case("bound", name, field_case, params, {"sigma": sigma, "role": role}))
    return out


def validate(sigmas, fit=(0.002, 0.02), counts=(40, 30, 30), methods=("robust", "field"), jobs: int = 1,
             cache_dir=None) -> list[dict]:
    """Simulated single-pass detection at each sigma against the bound's law fitted on the ``fit`` sigmas.

    Per (sigma, method): ``detection.evaluate``'s learned-baseline scores (AUC, detection at the ROC's 5 %
    point), the bound's q per mode band, and the AUC and detection the law fitted on ``fit`` predicts.
    """
    from bridge_monitor.studies.detection import evaluate
    from bridge_monitor.studies.runner import StudyError, run_cases

    rows, _ = run_cases(simulated_cases(sigmas, counts), jobs=jobs, cache_dir=cache_dir, desc="bound")
    b = scenario_bound("intact", lateral_overrides(0.0))
    out = []
    for method in methods:
        mine = []
        for sigma in sigmas:
            ev = evaluate([r for r in rows if r["sigma"] == sigma and r.get("method") == method], ("support_fixed",))
            if ev is None:
                raise StudyError(f"bound: no valid pass of {method} at sigma {sigma:g} in some role")
            mine.append({"method": method, "sigma": sigma, "auc": ev["support_fixed"]["auc"],
                         "detection": ev["support_fixed"]["roc_detection"], "mac_intact": ev["intact_mean"],
                         "mac_support_fixed": ev["support_fixed"]["mean"], "q": (1 / b.ratio(sigma)).tolist()})
        used = [r for r in mine if r["sigma"] in fit]
        law = DetectabilityLaw.fit([r["q"][b.law.mode] for r in used], [r["auc"] for r in used], b.law.mode)
        fitted = dataclasses.replace(b, law=law)
        for r in mine:
            r.update(law=dataclasses.asdict(law), predicted_auc=fitted.auc(r["sigma"]),
                     predicted_detection=fitted.detection(r["sigma"]), tolerance=fitted.tolerance())
        out += mine
    return out


def multipass(sigma: float, counts=(40, 100, 100), methods=("robust", "field"), passes: int = 20,
              trials: int = 100, jobs: int = 1, cache_dir=None, seed: int = 0, extra=(),
              seed_offset: int = 0) -> list[dict]:
    """The multi-pass decision (``decision.decide``, as ``assess --passes N``) on trials of ``passes`` passes.

    Trials: the pool's disjoint groups of ``passes`` (independent), and ``trials`` groups drawn without
    replacement from the pool (they share passes, so their spread understates the sampling error). Two
    statistics per trial: the decision on the per-pass MACs against the baseline's held-out MACs, and the
    MAC of the trial's mean shapes (aligned, averaged, normalised) against the baseline shapes, whose 5 %
    threshold is the intact trials' 5 % quantile. For the ``frequency`` method the decision is
    ``decision.decide_frequency`` on the passes' f1 against the baseline's healthy f1, as
    ``decision.decide_against`` does. ``extra``: overrides on top of the lateral-offset setting;
    ``seed_offset``: another set of passes (``simulated_cases``).
    """
    from bridge_monitor.estimation.baseline import aligned_shapes, held_out_macs, learn_baseline
    from bridge_monitor.estimation.decision import Decision, decide, decide_frequency
    from bridge_monitor.estimation.step4_mode_shapes import normalise_columns
    from bridge_monitor.studies.detection import _as_assessments, frequency_scores
    from bridge_monitor.studies.runner import run_cases

    rows, _ = run_cases(simulated_cases([sigma], counts, list(methods), list(extra), seed_offset), jobs=jobs,
                        cache_dir=cache_dir, desc="multipass")
    rng = np.random.default_rng(seed)
    out = []
    for method in methods:
        sub = [r for r in rows if r.get("method") == method and r.get("valid")]
        train = [r for r in sub if r["role"] == "train"]
        base = learn_baseline(_as_assessments(train), float(train[0]["bridge_length"]))
        pools = {}
        for state in ("intact", "support_fixed"):
            shapes = [np.asarray(r["mode_shapes"], float).T for r in sub if r["role"] == state]
            aligned = aligned_shapes(shapes, base.shapes)
            pools[state] = (aligned, held_out_macs(aligned, base.shapes))
        healthy = base.healthy_macs
        judge: Callable[..., Decision] = decide
        single = {s: pools[s][1] for s in pools}
        by_role = {role: [r for r in sub if r["role"] == role] for role in ("train", "intact", "support_fixed")}
        scored = frequency_scores(by_role, ("intact", "support_fixed"), 0.05)  # the frequency method: f1 decides
        if scored is not None and base.frequency is not None:  # as decide_against: each pass's f1, all healthy f1
            single = scored[0]  # the single-pass verdict's statistic, for the AUC
            pools = {s: (pools[s][0], np.array([r["frequencies_hz"][0] for r in by_role[s]])) for s in pools}
            healthy, judge = base.frequency.frequencies_hz, decide_frequency
        n_pool = min(len(p[1]) for p in pools.values())
        groups: dict[str, list[np.ndarray]] = {
            "disjoint": [np.arange(k, k + passes) for k in range(0, n_pool - passes + 1, passes)],
            "drawn": [rng.choice(n_pool, passes, replace=False) for _ in range(trials)]}
        for kind, idx in groups.items():
            res: dict = {"method": method, "sigma": sigma, "passes": passes, "trials": kind, "count": len(idx),
                   "single_pass_auc": None}
            mean_stat = {}
            for state, (aligned, macs) in pools.items():
                states = [judge(macs[g], healthy).state for g in idx]
                res[f"deviates_{state}"] = sum(s == "deviates" for s in states)
                mean_stat[state] = np.array([held_out_macs(normalise_columns(aligned[g].mean(axis=0))[None],
                                                           base.shapes)[0] for g in idx])
            thr = np.quantile(mean_stat["intact"], 0.05)
            res["mean_shape_mac"] = {s: float(np.mean(v)) for s, v in mean_stat.items()}
            res["mean_shape_detection"] = float(np.mean(mean_stat["support_fixed"] < thr))
            from bridge_monitor.studies.detection import auc

            res["single_pass_auc"] = auc(single["intact"], single["support_fixed"])
            res["mean_shape_auc"] = auc(mean_stat["intact"], mean_stat["support_fixed"])
            out.append(res)
    return out


def score(sigma: float, extra=(), method: str = "robust", counts=(40, 30, 30), jobs: int = 1,
          cache_dir=None) -> dict:
    """Simulated single-pass scores of ``method`` at one sigma with ``extra`` overrides (a sensor change)."""
    from bridge_monitor.studies.detection import evaluate
    from bridge_monitor.studies.runner import run_cases

    rows, _ = run_cases(simulated_cases([sigma], counts, [method], list(extra)), jobs=jobs, cache_dir=cache_dir,
                        desc="bound")
    ev = evaluate(rows, ("support_fixed",))
    if ev is None:
        from bridge_monitor.studies.runner import StudyError

        raise StudyError(f"bound: no valid pass of {method} at sigma {sigma:g} in some role")
    return {"sigma": sigma, "extra": list(extra), "method": method, "auc": ev["support_fixed"]["auc"],
            "detection": ev["support_fixed"]["roc_detection"], "mac_intact": ev["intact_mean"],
            "mac_support_fixed": ev["support_fixed"]["mean"]}


# python -m bridge_monitor.studies.bound validate|multipass|score SIGMA[,SIGMA] [JOBS] [methods=a,b] [k=v ...]
if __name__ == "__main__":
    import json
    import sys
    from pathlib import Path

    what, sig = sys.argv[1], [float(s) for s in sys.argv[2].split(",")]
    jobs_ = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    rest = sys.argv[4:]
    chosen = [a.split("=", 1)[1].split(",") for a in rest if a.startswith("methods=")]
    rest = [a for a in rest if not a.startswith("methods=")]
    cache = Path("study-results/cache")
    if what == "validate":
        result: object = validate(sig, jobs=jobs_, cache_dir=cache)
    elif what == "multipass":
        result = multipass(sig[0], methods=tuple(chosen[0]) if chosen else ("robust", "field"), jobs=jobs_,
                           cache_dir=cache, extra=rest)
    else:
        result = score(sig[0], rest, chosen[0][0] if chosen else "robust", jobs=jobs_, cache_dir=cache)
    print(json.dumps(result, indent=1))
