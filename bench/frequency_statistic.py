"""Bench: does the first natural frequency separate a seized support where the MAC does not?

Target-1 world (issue 21): the paper's convoy, isotropic road, lateral offset sigma per monitoring vehicle,
datasheet sensors (the ``realistic`` scenario's sensor keys), wheel-scale error 2e-3, speed +-10 % between
passes. Per pass: the robust method's Assessment (its MAC against a baseline learned from healthy passes) and
its D (Step 3, Eq. 22) with the instants of its columns, from which several f1 estimators read a frequency:

- ``svd_peak``: periodogram peak (Hann, zero-padded, parabolic) of the first modal coordinate history
  (right singular vector x singular value, Step 4);
- ``sum_peak``: the peak of the periodograms of D's rows summed (no SVD);
- ``esprit``: an ESPRIT fit of the first history (decimated to 50 Hz, band-limited, model order 6): the
  frequency of the damped sinusoid in the band with the largest amplitude.

The statistic per pass is |f - median of the healthy training passes|, its 5 % threshold the 95 % quantile of
the training passes'. Printed per sigma: AUC and detection at that threshold (and the false alarm it gives on
fresh intact passes) for the MAC and each frequency estimator; the simulated bridge's f1 (the simulator's modal
model, intact and seized) and the closed form of the simply supported Euler-Bernoulli beam.

    .venv/bin/python bench/frequency_statistic.py [--sigmas 0.02,0.1] [--passes 30,20,20] [--set k=v ...]
        [--train-set k=v ...] [--dump FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from bridge_monitor.estimation import methods, modal_frequency, stages
from bridge_monitor.estimation.baseline import aligned_shapes, held_out_macs, sine_baseline, split_passes
from bridge_monitor.estimation.step4_mode_shapes import normalise_columns
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.studies.bound import lateral_overrides
from bridge_monitor.studies.detection import auc, grade_overrides

SEEDS = {"train": 8_100_000, "intact": 8_200_000, "support_fixed": 8_300_000}
TARGET1 = (*grade_overrides("realistic"), "sensors.odometry.wheel_circumference_error=2e-3",
           "passes.speed_spread=0.1")


def esprit_frequency(x: np.ndarray, dt: float, band=modal_frequency.DEFAULT_BAND_HZ, rate: float = 50.0,
                     order: int = 6) -> float:
    """ESPRIT on a record decimated to about ``rate`` Hz: the in-band pole with the largest amplitude [Hz]."""
    from scipy.signal import decimate

    q = max(1, round(1 / (dt * rate)))
    y = decimate(x - x.mean(), q, zero_phase=True) if q > 1 else x - x.mean()
    ts = dt * q
    n = y.size
    rows = n // 2
    h = np.lib.stride_tricks.sliding_window_view(y, n - rows + 1)[:rows]  # Hankel (rows, n - rows + 1)
    u, _, _ = np.linalg.svd(h, full_matrices=False)
    us = u[:, :order]
    phi = np.linalg.lstsq(us[:-1], us[1:], rcond=None)[0]
    z = np.linalg.eigvals(phi)
    f = np.abs(np.angle(z)) / (2 * np.pi * ts)
    vander = z[None, :] ** np.arange(n)[:, None]
    amp = np.abs(np.linalg.lstsq(vander, y.astype(complex), rcond=None)[0])
    ok = (f >= band[0]) & (f <= band[1]) & (np.abs(z) < 1.2)
    return float(f[ok][np.argmax(amp[ok])]) if ok.any() else float("nan")


def sum_peak(d: np.ndarray, dt: float, band=modal_frequency.DEFAULT_BAND_HZ, pad: int = 16) -> float:
    """Peak of the summed periodograms of D's rows (parabolic refinement) [Hz]."""
    n = d.shape[1]
    nfft = 1 << int(np.ceil(np.log2(pad * n)))
    p = np.sum(np.abs(np.fft.rfft((d - d.mean(axis=1, keepdims=True)) * np.hanning(n), nfft, axis=1)) ** 2, axis=0)
    f = np.fft.rfftfreq(nfft, dt)
    inside = np.flatnonzero((f >= band[0]) & (f <= band[1]))
    k = int(inside[np.argmax(p[inside])])
    a, b, c = np.log(p[k - 1:k + 2])
    return float(f[k] + 0.5 * (a - c) / (a - 2 * b + c) * (f[1] - f[0]))


def passes(sigma: float, role: str, count: int, extra=(), method: str = "robust", world=TARGET1, offset: int = 0):
    """(assessment, D, times, conditions) of ``count`` passes of one role (seeds from ``SEEDS[role] + offset``)."""
    over = lateral_overrides(sigma, (*world, *extra))
    sc = load_scenario("intact" if role != "support_fixed" else "support_fixed", over)
    first = SEEDS[role] + offset
    res = simulate(sc.with_overrides({"sensors.noise_seed": first}))
    est = methods.create(dataclasses.replace(sc.estimator_config(), method=method))
    captured: dict = {}
    original = stages.assess_d

    def capture(d, *args, **kwargs):
        captured["d"], captured["times"] = np.asarray(d), kwargs.get("times", args[6] if len(args) > 6 else None)
        return original(d, *args, **kwargs)

    stages.assess_d = capture
    try:
        out = []
        for seed in range(first, first + count):
            one = res.result_for_seed(seed)
            a = est.run(one.pass_data)
            if a.valid:
                out.append((a, captured["d"], captured["times"], one.conditions))
    finally:
        stages.assess_d = original
    return out, res


#: Fixed frequency grid [Hz] of the spectra compared by ``spectral_cosines`` (the robust window's zero-padded
#: spectrum interpolated onto it).
GRID_HZ = np.arange(2.0, 12.0 + 1e-9, 0.05)


def spectrum(x: np.ndarray, dt: float) -> np.ndarray:
    """Hann-windowed, zero-padded magnitude spectrum of the rows of x, powers summed, on GRID_HZ, unit norm."""
    x = np.atleast_2d(x)
    n = x.shape[1]
    nfft = 1 << int(np.ceil(np.log2(16 * n)))
    p = np.sum(np.abs(np.fft.rfft((x - x.mean(axis=1, keepdims=True)) * np.hanning(n), nfft, axis=1)) ** 2, axis=0)
    s = np.interp(GRID_HZ, np.fft.rfftfreq(nfft, dt), np.sqrt(p))
    return s / np.linalg.norm(s)


def spectral_cosines(spectra: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per role, each pass's spectrum's cosine with the mean spectrum of the even training passes (the odd
    training passes are the held-out healthy distribution): a MAC of spectra, lower is worse."""
    even, odd = split_passes(len(spectra["train"]))
    mean = spectra["train"][even].mean(axis=0)
    mean /= np.linalg.norm(mean)
    out = {"train": spectra["train"][odd] @ mean}
    return out | {r: spectra[r] @ mean for r in ("intact", "support_fixed")}


def frequencies(d, times) -> dict[str, float]:
    """Every estimator's f1 [Hz] of one pass."""
    dt = float(np.median(np.diff(times)))
    h = modal_frequency.modal_histories(d, 1)[0]
    return {"svd_peak": modal_frequency.peak_frequency(h, dt), "sum_peak": sum_peak(d, dt),
            "esprit": esprit_frequency(h, dt)}


def closed_form_f1(sc) -> float:
    """f1 = pi / (2 L^2) sqrt(EI / m) of the simply supported Euler-Bernoulli beam [Hz]."""
    length, ei, m = sc["bridge.length"], sc["bridge.flexural_rigidity"], sc["bridge.mass_per_length"]
    return float(np.pi / (2 * length ** 2) * np.sqrt(ei / m))


def detection(train: np.ndarray, intact: np.ndarray, damaged: np.ndarray, lower_is_damage: bool):
    """(AUC, detection, fresh false alarm) at the training passes' 5 % threshold."""
    if lower_is_damage:
        train, intact, damaged = -train, -intact, -damaged
    thr = np.quantile(train, 0.95)
    return auc(-intact, -damaged), float(np.mean(damaged > thr)), float(np.mean(intact > thr))


def held_out(got: dict, length: float) -> dict[str, np.ndarray]:
    """Per role, the passes' averaged MACs against the mean shapes of the even training passes (the odd
    training passes are the held-out healthy distribution, as ``learn_baseline`` splits them)."""
    def shapes(role):
        return [np.asarray(a.mode_shapes, float).T for a, *_ in got[role]]

    train = shapes("train")
    ref = sine_baseline(got["train"][0][0].positions_m, length, train[0].shape[1]).shapes
    even, odd = split_passes(len(train))
    mean = normalise_columns(aligned_shapes(train, ref)[even].mean(axis=0))
    out = {"train": held_out_macs(aligned_shapes(train, ref)[odd], mean)}
    return out | {r: held_out_macs(aligned_shapes(shapes(r), mean), mean) for r in ("intact", "support_fixed")}


def closed_form_check() -> None:
    """One noise-free pass per state, paper convoy, no lateral offset, trucks on and off: f1 per method."""
    for trucks in ("false", "true"):
        for role in ("train", "support_fixed"):
            for method in ("paper", "robust"):
                got, res = passes(0.0, role, 1, (f"convoy.trucks.enabled={trucks}",), method, world=())
                _, d, t, _ = got[0]
                print(f"trucks {trucks:5s} {'intact' if role == 'train' else role:13s} {method:6s} window "
                      f"{t[-1] - t[0]:.2f} s: f1 {modal_frequency.pass_frequencies(d, t)[0]:.3f} Hz (simulator "
                      f"{res.modes.frequencies_hz[0]:.3f}, closed form {closed_form_f1(res.scenario):.3f})")


def multipass(dump_file: str, passes_per_trial: int = 20, trials: int = 100, seed: int = 0) -> None:
    """The multi-pass decision (``decision.decide``, one-sided Mann-Whitney against the held-out healthy half) on
    trials of ``passes_per_trial`` passes from a ``--dump`` file: disjoint groups, and ``trials`` drawn groups.
    This is the frequency rule before ``decision.decide_frequency``; bench/frequency_decision.py measures that."""
    from bridge_monitor.estimation.decision import decide

    rng = np.random.default_rng(seed)
    for key, doc in json.loads(Path(dump_file).read_text()).items():
        if "/" in key:
            continue
        even, odd = split_passes(len(doc["train"]["freq"]))
        stats = {"MAC": {r: np.array(doc[r]["mac"]) for r in doc}}
        f = {r: np.array([x["svd_peak"] for x in doc[r]["freq"]]) for r in doc}
        center = np.median(f["train"][even])
        stats["svd_peak"] = {r: -np.abs(f[r] - center) for r in doc} | {"train": -np.abs(f["train"][odd] - center)}
        for name, sc in stats.items():
            n_pool = min(len(sc["intact"]), len(sc["support_fixed"]))
            groups = {"disjoint": [np.arange(k, k + passes_per_trial)
                                   for k in range(0, n_pool - passes_per_trial + 1, passes_per_trial)],
                      "drawn": [rng.choice(n_pool, passes_per_trial, replace=False) for _ in range(trials)]}
            for kind, idx in groups.items():
                hits = {s: sum(decide(sc[s][g], sc["train"]).state == "deviates" for g in idx)
                        for s in ("intact", "support_fixed")}
                print(f"sigma {key}: {name:9s} {kind:8s} {len(idx):3d} trials of {passes_per_trial}: deviates "
                      f"intact {hits['intact']}, support_fixed {hits['support_fixed']} "
                      f"(healthy reference {len(sc['train'])} passes)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigmas", default="0.02,0.1")
    ap.add_argument("--passes", default="30,20,20", help="train,intact,support_fixed")
    ap.add_argument("--method", default="robust")
    ap.add_argument("--set", action="append", default=[], help="extra scenario override k=v")
    ap.add_argument("--train-set", action="append", default=[],
                    help="override for the training (healthy baseline) passes only, after --set")
    ap.add_argument("--closed-form", action="store_true",
                    help="only the noise-free check of f1 against the simulator and the closed form")
    ap.add_argument("--multipass", metavar="DUMP", help="only the multi-pass decision on a --dump file's passes")
    ap.add_argument("--dump", help="write every pass's MAC and frequencies to this JSON file")
    args = ap.parse_args()
    if args.multipass:
        multipass(args.multipass)
        return
    if args.closed_form:
        closed_form_check()
        return
    counts = [int(c) for c in args.passes.split(",")]
    dump = {}
    for sigma in (float(s) for s in args.sigmas.split(",")):
        t0 = time.time()
        got = {}
        for role, n in zip(SEEDS, counts, strict=True):
            extra = [*args.set, *(args.train_set if role == "train" else [])]
            got[role], res = passes(sigma, role, n, extra, args.method)
            if role != "intact":
                print(f"simulator f1 ({'intact' if role == 'train' else role}): {res.modes.frequencies_hz[0]:.3f} Hz",
                      end="; ")
        print(f"closed form (simply supported): {closed_form_f1(res.scenario):.3f} Hz")
        mac = held_out(got, float(res.pass_data.bridge_length))
        print(f"sigma {sigma:g} m, {args.method}, passes {[len(v) for v in got.values()]} ({time.time() - t0:.0f} s)")
        a_, det, fa = detection(mac["train"], mac["intact"], mac["support_fixed"], lower_is_damage=True)
        print(f"  {'MAC':10s} AUC {a_:.3f}  detection {det:.2f}  FA fresh {fa:.2f}  "
              f"mean intact {mac['intact'].mean():.4f} sf {mac['support_fixed'].mean():.4f}")
        freq = {r: [frequencies(d, t) for _, d, t, _ in got[r]] for r in got}
        for name, pick in (("spec_sum", lambda d: d), ("spec_svd", lambda d: modal_frequency.modal_histories(d, 1))):
            spectra = {r: np.array([spectrum(pick(d), float(np.median(np.diff(t)))) for _, d, t, _ in got[r]])
                       for r in got}
            cos = spectral_cosines(spectra)
            a_, det, fa = detection(cos["train"], cos["intact"], cos["support_fixed"], lower_is_damage=True)
            print(f"  {name:10s} AUC {a_:.3f}  detection {det:.2f}  FA fresh {fa:.2f}  cosine intact "
                  f"{np.median(cos['intact']):.3f} sf {np.median(cos['support_fixed']):.3f}")
            for r in got:
                for k, c in enumerate(cos[r] if r != "train" else []):
                    freq[r][k][name] = float(c)
            dump_cos = dump.setdefault(f"{sigma:g}/{name}", {})
            dump_cos.update({r: cos[r].tolist() for r in cos})
        dump[f"{sigma:g}"] = {r: {"mac": mac[r].tolist(), "freq": freq[r],
                                  "speed": [c.speed if c is not None else None for *_, c in got[r]]} for r in got}
        for name in freq["train"][0]:
            f = {r: np.array([x[name] for x in freq[r]]) for r in freq}
            med = np.nanmedian(f["train"])
            dev = {r: np.abs(np.nan_to_num(v, nan=0.0) - med) for r, v in f.items()}
            a_, det, fa = detection(dev["train"], dev["intact"], dev["support_fixed"], lower_is_damage=False)
            print(f"  {name:10s} AUC {a_:.3f}  detection {det:.2f}  FA fresh {fa:.2f}  f1 intact "
                  f"{np.nanmedian(f['intact']):.3f} (IQR {np.subtract(*np.nanpercentile(f['intact'], [75, 25])):.3f})"
                  f" sf {np.nanmedian(f['support_fixed']):.3f} Hz")

    if args.dump:
        Path(args.dump).write_text(json.dumps(dump, indent=1))


if __name__ == "__main__":
    main()
