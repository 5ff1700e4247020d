"""Study of the robust estimator (issue 12): ablation and target tables against the paper method.

Run: nice -n 10 .venv/bin/python bench/robust_study.py [--passes N] [--only NAME ...]
Each case simulates one clean pass per state, prepares each estimator once and assesses N noisy
realisations (noise drawn on the clean sensor outputs, no re-simulation), so 100 passes cost about
a second per method. Single-pass statistics: AUC of intact MAC above damaged MAC, detection at 5 %
false alarm (threshold = the intact 5 % quantile), passes per state for a two-sample t-test at
alpha 0.05, power 0.8 (``studies.power.samples_per_group``). Baseline: sine shapes.
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from bridge_monitor.estimation import Estimator  # noqa: E402
from bridge_monitor.estimation.robust.method import RobustConfig, RobustEstimator  # noqa: E402
from bridge_monitor.pass_data import PassData, VehicleRecord  # noqa: E402
from bridge_monitor.scenario import load_scenario  # noqa: E402
from bridge_monitor.simulation import simulate  # noqa: E402
from bridge_monitor.simulation.sensors import add_noise, float32_round  # noqa: E402
from bridge_monitor.studies.power import samples_per_group  # noqa: E402

#: "Datasheet" grade: MEMS accelerometer 100 ug/sqrt(Hz) at 1 kHz, laser 20 um sigma.
ACCEL_SIGMA = 9.80665e-4 * np.sqrt(500.0)
LASER_SIGMA = 20e-6

METHODS = {
    "paper": lambda: Estimator(),
    "robust": lambda: RobustEstimator(),
    "pointwise, no band-pass": lambda: RobustEstimator(robust=RobustConfig(band_hz=None, conversion="pointwise")),
    "band-pass + pointwise": lambda: RobustEstimator(robust=RobustConfig(conversion="pointwise")),
    "sweep, no band-pass": lambda: RobustEstimator(robust=RobustConfig(band_hz=None)),
    "band-pass + sweep (paper window)": lambda: RobustEstimator(robust=RobustConfig(window="paper")),
}

_SIMS: dict = {}


def clean(scenario: str, overrides: tuple = ()) -> PassData:
    """The clean (noise-free) pass of a scenario with overrides, simulated once per process."""
    key = (scenario, overrides)
    if key not in _SIMS:
        _SIMS[key] = simulate(load_scenario(scenario).with_overrides(list(overrides))).clean_pass_data
    return _SIMS[key]


def noisy(p: PassData, seed: int, grade: tuple) -> PassData:
    """One noisy realisation: ("datasheet", factor) white accelerometer and laser noise of the datasheet
    sigmas times factor; ("relative", level) the paper's Sec. 3.2.3 noise (``add_noise``)."""
    kind, level = grade
    if kind == "relative":
        return add_noise(p, level, seed)
    rng = np.random.default_rng(seed)
    vehicles = []
    for v in p.vehicles:
        acc = v.specific_force + rng.normal(0.0, level * ACCEL_SIGMA, len(v))
        rng_ = float32_round(v.laser_range + rng.normal(0.0, level * LASER_SIGMA, len(v)))
        vehicles.append(VehicleRecord(v.stamps, acc, rng_, v.distance, v.speed))
    return PassData(tuple(vehicles), p.bridge_start, p.bridge_length, p.sequence)


def macs(method: str, p: PassData, grade: tuple, seeds) -> np.ndarray:
    """mac_mean of every noisy realisation (NaN for invalid ones)."""
    est = METHODS[method]()
    est.prepare(p)
    out = []
    for s in seeds:
        a = est.run(noisy(p, s, grade) if grade else p)
        out.append(a.mac_mean if a.valid else np.nan)
    return np.asarray(out)


def detection(healthy: np.ndarray, damaged: np.ndarray) -> dict:
    """AUC (P(healthy MAC > damaged MAC)), detection at 5 % false alarm, passes per state."""
    h, d = healthy[np.isfinite(healthy)], damaged[np.isfinite(damaged)]
    auc = float(np.mean(h[:, None] > d[None, :]) + 0.5 * np.mean(h[:, None] == d[None, :]))
    thr = np.quantile(h, 0.05)
    det = float(np.mean(d < thr))
    delta = float(np.mean(h) - np.mean(d))
    sigma = float(np.sqrt(0.5 * (np.var(h, ddof=1) + np.var(d, ddof=1))))
    need = samples_per_group(delta, sigma) if delta > 0 else None
    return {"auc": auc, "det5": det, "passes": need, "mean_h": float(np.mean(h)), "mean_d": float(np.mean(d)),
            "std_h": float(np.std(h, ddof=1)), "std_d": float(np.std(d, ddof=1))}


def fmt_row(name: str, r: dict) -> str:
    need = "inf" if r["passes"] is None else str(r["passes"])
    return (f"| {name} | {r['mean_h']:.3f} ± {r['std_h']:.3f} | {r['mean_d']:.3f} ± {r['std_d']:.3f} | "
            f"{r['auc']:.3f} | {r['det5']:.2f} | {need} |")


HEADER = "| method | intact | support_fixed | AUC | det. @5 % FA | passes/state |\n|---|---|---|---|---|---|"


def noise_table(title: str, grade: tuple, overrides: tuple, passes: int, methods) -> None:
    print(f"\n### {title} ({passes} passes per state)\n\n{HEADER}")
    for name in methods:
        t0 = time.perf_counter()
        h = macs(name, clean("intact", overrides), grade, range(passes))
        d = macs(name, clean("support_fixed", overrides), grade, range(10_000, 10_000 + passes))
        print(fmt_row(name, detection(h, d)) + f" <!-- {time.perf_counter() - t0:.1f} s -->", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=100)
    args = ap.parse_args()
    noise_table("datasheet noise, paper geometry", ("datasheet", 1.0), (), args.passes, list(METHODS))


if __name__ == "__main__":
    main()
