"""Target 3 of the field issue: a per-vehicle wheel-scale error, robust against field (docs/field_estimator.md).

Run: nice -n 10 .venv/bin/python bench/field_study.py [--passes N] [--cases NAME ...] [--seed0 S] [--worst K]
     [--set K=V] [--ratios] [--envelope] [--window]

For each case, intact and support_fixed passes of seeds 1000 .. 1000+N-1 (each seed draws every vehicle's
scale error, N(0, e^2), and the sensor noise, the same draws in both states), assessed by `robust`, `field`
and `field` in the leader's frame (the convoy-mean normalisation off). Prints per method the mean MAC of
each state (± its standard deviation), the AUC (P(intact MAC > support_fixed MAC) over all pairs), the
valid passes, and the shift of each state's mean from the same method's error-free case.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from bridge_monitor.estimation import methods  # noqa: E402
from bridge_monitor.estimation.field.method import FieldConfig, FieldEstimator  # noqa: E402
from bridge_monitor.simulation import simulate  # noqa: E402
from bridge_monitor.simulation.scenario import load_scenario  # noqa: E402
from bridge_monitor.simulation.sensors import SensorModel  # noqa: E402

WHEEL = "sensors.odometry.wheel_circumference_error"
#: name -> (intact scenario, damaged scenario, overrides)
CASES = {
    "error-free": ("intact", "support_fixed", []),
    "e=2e-3": ("intact", "support_fixed", [f"{WHEEL}=0.002"]),
    "e=1e-2": ("intact", "support_fixed", [f"{WHEEL}=0.01"]),
    "realistic": ("realistic", "realistic_support_fixed", []),
    "realistic, e=1e-2": ("realistic", "realistic_support_fixed", [f"{WHEEL}=0.01"]),
    # the accelerometer's white noise alone (100 ug/sqrt(Hz)), with and without 1 % wheels
    "accel noise": ("intact", "support_fixed", ["sensors.accelerometer.noise_density=9.80665e-4"]),
    "accel noise, e=1e-2": ("intact", "support_fixed", ["sensors.accelerometer.noise_density=9.80665e-4",
                                                        f"{WHEEL}=0.01"]),
    # the same with every method's Eq. 7 drift fitted by per-vehicle clocks (field's default is the leader's line)
    "accel noise, e=1e-2, vehicle_clocks": ("intact", "support_fixed", [
        "sensors.accelerometer.noise_density=9.80665e-4", f"{WHEEL}=0.01",
        "estimation.field.drift_model=vehicle_clocks"]),
}
VARIANTS = ("robust", "field", "field (leader frame)")
#: One factor at a time around the default convoy, intact, for --envelope.
ENVELOPE = (
    [], ["convoy.speed=8"], ["convoy.speed=13"], ["convoy.speed=15"], ["road.profile=EG1"], ["road.profile=ST1"],
    ["road.profile=ST3"], ["convoy.monitoring.spacing=2"], ["convoy.monitoring.count=6"], ["bridge.length=20"],
)


def estimator(variant: str, sc):
    cfg = sc.estimator_config()
    if variant == "field (leader frame)":
        return FieldEstimator(dataclasses.replace(cfg, method="field"), field=FieldConfig(frame="leader"))
    return methods.create(dataclasses.replace(cfg, method=variant))


def macs(scenario: str, overrides: list[str], passes: int, seed0: int = 1000) -> dict[str, np.ndarray]:
    """Mean MAC per pass (NaN: invalid) of each variant, seeds seed0.. ."""
    sc = load_scenario(scenario, overrides=list(overrides))
    res = simulate(sc)
    ests = {v: estimator(v, sc) for v in VARIANTS}
    out = {v: np.full(passes, np.nan) for v in VARIANTS}
    for i in range(passes):
        p = res.pass_for_seed(seed0 + i)
        for v, est in ests.items():
            a = est.run(p)
            out[v][i] = a.mac_mean if a.valid else np.nan
    return out


def auc(intact: np.ndarray, damaged: np.ndarray) -> float:
    a, b = intact[np.isfinite(intact)], damaged[np.isfinite(damaged)]
    if not (a.size and b.size):
        return float("nan")
    return float(np.mean((a[:, None] > b[None, :]) + 0.5 * (a[:, None] == b[None, :])))


def ratio_errors(scenario: str, passes: int, error: float = 0.01) -> np.ndarray:
    """Per pass, the largest |fitted s_1 / s_v - true s_1 / s_v| over the followers (``SensorModel.wheel_scale``)."""
    sc = load_scenario(scenario, overrides=[f"{WHEEL}={error}"])
    res, model = simulate(sc), SensorModel.from_scenario(sc)
    est = estimator("field", sc)
    out = []
    for seed in range(1000, 1000 + passes):
        a = est.run(res.pass_for_seed(seed))
        s = np.array([model.wheel_scale(seed, v) for v in range(sc["convoy.monitoring.count"])])
        out.append(np.max(np.abs(np.array(a.window["scale_ratio"]) - s[0] / s)) if a.valid else np.nan)
    return np.array(out)


def envelope(passes: int, error: float = 0.01) -> None:
    """Per one-factor case: field's intact mean MAC with ``error`` wheels minus its error-free MAC, and how
    many followers' scale stages were refused."""
    print(f"| case | field error-free | field, e={error:g}: mean ± sd | Δ | stages refused | robust, e={error:g} |")
    print("|---|---|---|---|---|---|")
    for over in ENVELOPE:
        clean_sc = load_scenario("intact", overrides=list(over))
        clean = estimator("field", clean_sc).run(simulate(clean_sc).pass_data).mac_mean
        sc = load_scenario("intact", overrides=[*over, f"{WHEEL}={error}"])
        res = simulate(sc)
        field, robust = estimator("field", sc), estimator("robust", sc)
        got, rob, refused = [], [], 0
        for seed in range(1000, 1000 + passes):
            p = res.pass_for_seed(seed)
            a = field.run(p)
            got.append(a.mac_mean if a.valid else np.nan)
            refused += sum(bool(r) for r in a.window.get("scale_reasons", [])) if a.valid else 0
            b = robust.run(p)
            rob.append(b.mac_mean if b.valid else np.nan)
        g = np.array(got)
        print(f"| {' '.join(over) or 'default'} | {clean:.4f} | {np.nanmean(g):.4f} ± {np.nanstd(g):.4f} "
              f"({int(np.isfinite(g).sum())}/{passes} valid) | {np.nanmean(g) - clean:+.4f} | {refused} | "
              f"{np.nanmean(rob):.4f} |", flush=True)


def window(passes: int, error: float = 0.01) -> None:
    """field on the whole simulated record against the record cut to the bridge +- 1 m by count distance (the
    sync node's default window), intact, ``error`` wheels."""
    from bridge_monitor.estimation.synchronisation import crop_slice

    sc = load_scenario("intact", overrides=[f"{WHEEL}={error}"])
    res, est = simulate(sc), estimator("field", sc)
    for seed in range(1000, 1000 + passes):
        p = res.pass_for_seed(seed)
        lo, hi = p.bridge_start - 1.0, p.bridge_start + p.bridge_length + 1.0
        cut = dataclasses.replace(p, vehicles=tuple(v.slice(crop_slice(v.distance, lo, hi)) for v in p.vehicles))
        a, b = est.run(p), est.run(cut)
        got = f"{b.mac_mean:.5f}, difference {b.mac_mean - a.mac_mean:+.1e}" if b.valid else f"invalid: {b.reason}"
        print(f"seed {seed}: whole record {a.mac_mean:.5f}, bridge +- 1 m {got}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=20)
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--seed0", type=int, default=1000, help="first pass seed (default 1000)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scenario override added to every case (repeatable)")
    ap.add_argument("--worst", type=int, default=0, metavar="K",
                    help="also name the K intact passes field scores lowest")
    ap.add_argument("--ratios", action="store_true", help="only the scale estimate's error, 1 %% wheels, "
                    "ideal and realistic sensors")
    ap.add_argument("--envelope", action="store_true", help="only the one-factor cases around the default, "
                    "intact, 1 %% wheels")
    ap.add_argument("--window", action="store_true", help="only the whole record against the sync node's "
                    "default window (bridge +- 1 m), intact, 1 %% wheels")
    args = ap.parse_args()
    if args.window:
        window(args.passes)
        return
    if args.envelope:
        envelope(args.passes)
        return
    if args.ratios:
        for scenario in ("intact", "realistic"):
            err = ratio_errors(scenario, args.passes) * 1e6
            print(f"{scenario}, 1 % wheels, seeds 1000..{999 + args.passes}: largest |ratio error| per pass "
                  f"{np.nanmin(err):.1f}..{np.nanmax(err):.1f} ppm, median {np.nanmedian(err):.1f} ppm")
        return
    ref: dict[tuple[str, str], float] = {}
    print("| case | method | intact | support_fixed | AUC | valid | Δ intact | Δ sf |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.cases:
        t0 = time.time()
        intact, damaged, over = CASES[name]
        over = [*over, *args.set]
        mi, md = macs(intact, over, args.passes, args.seed0), macs(damaged, over, args.passes, args.seed0)
        for v in VARIANTS:
            a, b = mi[v], md[v]
            ma, mb = float(np.nanmean(a)), float(np.nanmean(b))
            base = name.split(", e=")[0] if name not in ("e=2e-3", "e=1e-2") else "error-free"
            if name == base:
                ref[(v, "i")], ref[(v, "d")] = ma, mb
            da = f"{ma - ref[(v, 'i')]:+.4f}" if (v, "i") in ref else "—"
            db = f"{mb - ref[(v, 'd')]:+.4f}" if (v, "d") in ref else "—"
            valid = f"{int(np.isfinite(a).sum())}/{int(np.isfinite(b).sum())}"
            print(f"| {name} | {v} | {ma:.4f} ± {np.nanstd(a):.4f} | {mb:.4f} ± {np.nanstd(b):.4f} | "
                  f"{auc(a, b):.3f} | {valid} | {da} | {db} |", flush=True)
        if args.worst:
            low = np.argsort(mi["field"])[:args.worst]
            worst = ", ".join(f"seed {args.seed0 + i}: field {mi['field'][i]:.4f}, robust {mi['robust'][i]:.4f}"
                              for i in low)
            print(f"<!-- {name}, intact, the {args.worst} lowest field passes: {worst} -->", flush=True)
        print(f"<!-- {name}: {time.time() - t0:.0f} s -->", flush=True)


if __name__ == "__main__":
    main()
