"""Road-profile alignment of the vehicles: follower position error against truth, counts vs counts + alignment.

    nice -n 10 .venv/bin/python bench/alignment_study.py [--quick]

For each case (profile x speed x count step x speed variation x circumference error) one pass of the
``intact`` scenario is simulated. Each vehicle's tire counts are re-made from its true position with
a per-vehicle circumference scale error e_k (``floor(x (1 + e_k) / q) q``, e_k = e x (+1, -1, +0.5,
-0.5) front to back, the leader included) and fitted as the estimator does (``fit_crop`` over the whole
record); Step 1 (``forced_displacement``) gives u. ``align_convoy`` then aligns vehicles 2..n.

Printed per case, over the bridge, the rms over followers of:
- ``rel``: the error that Step 2 sees, the follower's position minus the leader's position at the same
  true point (zero when both sit on the same road point), for counts and for counts + alignment;
- ``abs``: the follower's error against the true position (includes the leader's own error, which
  aligning to the leader cannot remove);
and how many followers' alignments were used.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.estimation.robust.alignment import align_convoy
from bridge_monitor.estimation.step1_forced_displacement import forced_displacement
from bridge_monitor.estimation.synchronisation import fit_crop
from bridge_monitor.scenario import load_scenario
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.sensors import quantise_distance

SCALE_PATTERN = (1.0, -1.0, 0.5, -0.5)


def simulate_case(profile="GD1", speed=10.0, variation=0.0, scenario="intact", extra=()):
    """One simulated pass with exact counts kept in truth (the counts are re-made by convoy_inputs)."""
    ov = [f"road.profile={profile}", f"convoy.speed={speed}", f"convoy.speed_variation.amplitude={variation}",
          *extra]
    return simulate(load_scenario(scenario, overrides=ov))


def convoy_inputs(res, quantum, scale_errors=(), gravity=9.80665, knot_spacing_s=0.1):
    """Per vehicle (stamps, count-fit positions, forced displacement u, true positions), route frame.

    ``scale_errors[k]`` is vehicle k's circumference error (missing entries: 0).
    """
    out = []
    for k, rec in enumerate(res.pass_data.vehicles):
        t = np.asarray(rec.stamps, dtype=float)
        x_true = np.interp(t, res.truth.times, res.truth.position[k])
        e = scale_errors[k] if k < len(scale_errors) else 0.0
        counts = quantise_distance(x_true * (1.0 + e), quantum)
        x_fit, _ = fit_crop(t, counts, slice(0, t.size), knot_spacing_s, "auto")
        u = forced_displacement(t, rec.specific_force, rec.laser_range, gravity)
        out.append((t, x_fit, u, x_true))
    return out


def follower_errors(inputs, xs_est, lo, hi):
    """(rel, abs) rms errors over true positions in [lo, hi] of vehicles 2..n given estimated positions."""
    xt1 = inputs[0][3]
    err1 = xs_est[0] - xt1  # leader error as a function of its true position
    rel, ab = [], []
    for (_, _, _, xt), xe in zip(inputs[1:], xs_est[1:], strict=True):
        on = (xt >= lo) & (xt <= hi)
        e = xe[on] - xt[on]
        ab.append(np.sqrt(np.mean(e**2)))
        rel.append(np.sqrt(np.mean((e - np.interp(xt[on], xt1, err1)) ** 2)))
    return float(np.sqrt(np.mean(np.square(rel)))), float(np.sqrt(np.mean(np.square(ab))))


def run_case(res, quantum, scale_error, **kw):
    """Counts-only and aligned (rel, abs) errors [m] over the bridge, alignments used, seconds per pair."""
    inputs = convoy_inputs(res, quantum, [scale_error * f for f in SCALE_PATTERN])
    lo = res.pass_data.bridge_start
    hi = lo + res.pass_data.bridge_length
    counts = [x for _, x, _, _ in inputs]
    t0 = time.perf_counter()
    als = align_convoy([i[0] for i in inputs], counts, [i[2] for i in inputs], quantum=quantum, **kw)
    dt = (time.perf_counter() - t0) / max(len(als), 1)
    aligned = [counts[0]] + [a.x for a in als]
    return (follower_errors(inputs, counts, lo, hi), follower_errors(inputs, aligned, lo, hi),
            sum(a.used for a in als), len(als), dt, als)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="GD1 only, 10 and 13 m/s")
    args = ap.parse_args(argv)
    profiles = ("GD1",) if args.quick else ("EG1", "GD1", "ST1")
    speeds = (10.0, 13.0) if args.quick else (8.0, 10.0, 13.0, 15.0)
    print("rms follower position error over the bridge [mm]: rel = vs the leader at the same true point "
          "(what Step 2 sees), abs = vs truth")
    print(f"{'profile':7} {'v':>4} {'q_mm':>5} {'var':>4} {'e_circ':>7} | {'count rel':>9} {'abs':>7} | "
          f"{'align rel':>9} {'abs':>7} | used  ms/pair")
    worst = 0.0
    for prof, v, var in itertools.product(profiles, speeds, (0.0, 0.02)):
        res = simulate_case(prof, v, var)
        for q, e in itertools.product((0.001, 0.01, 0.02), (0.0, 2e-4, 1e-3)):
            (cr, ca), (ar, aa), used, n, dt, _ = run_case(res, q, e)
            worst = max(worst, ar)
            print(f"{prof:7} {v:4.0f} {q * 1e3:5.0f} {var:4.2f} {e:7.0e} | {cr * 1e3:9.3f} {ca * 1e3:7.3f} | "
                  f"{ar * 1e3:9.3f} {aa * 1e3:7.3f} | {used}/{n}  {dt * 1e3:6.1f}", flush=True)
    print(f"worst aligned rel error: {worst * 1e3:.3f} mm")


if __name__ == "__main__":
    main()
