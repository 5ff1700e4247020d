"""What position_tail_s 0 and position_solver active_set / warm change: MACs and estimate CPU against the defaults.

    .venv/bin/python bench/position_fit_options.py [--quick]

For every case (varying-speed scenarios, so the set-membership fit is used) and method, one pass is
estimated with the defaults (tail 0.5 s, full LP), with ``position_solver=active_set`` and ``warm`` (the same
LP's optimum: the MACs should agree to ~1e-12 where it is unique) and with ``active_set`` and ``position_tail_s=0``
(no samples after the crop: the MACs move by the fit's end effects). Printed: the mean MAC of each, the
largest per-mode MAC difference of each option against the defaults, and the CPU time of each run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario

CASES = [("realistic", []), ("realistic_support_fixed", []), ("field", []), ("field_support_fixed", []),
         ("intact", ["convoy.speed_variation.amplitude=0.02"]), ("realistic", ["sensors.noise_seed=7"]),
         ("realistic", ["convoy.speed=12"]), ("realistic", ["convoy.speed_variation.period=1.5"]),
         ("intact", ["convoy.speed_variation.amplitude=0.02", "convoy.speed=13"])]
OPTIONS = [("defaults", {}), ("active_set", {"position_solver": "active_set"}), ("warm", {"position_solver": "warm"}),
           ("+ tail 0", {"position_solver": "active_set", "position_tail_s": 0.0})]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the first three cases only")
    args = ap.parse_args()
    worst = {label: 0.0 for label, _ in OPTIONS[1:]}
    cpu = {label: 0.0 for label, _ in OPTIONS}
    print(f"{'case':52s} {'method':7s} " + " ".join(f"{label:>10s}" for label, _ in OPTIONS)
          + "  max|dMAC| active_set, warm, + tail 0")
    for name, over in CASES[:3] if args.quick else CASES:
        pd = simulate(load_scenario(name, over)).pass_data
        for method in ("paper", "robust", "field"):
            macs = {}
            for label, opts in OPTIONS:
                t = time.process_time()
                a = estimate(pd, EstimatorConfig(method=method, **opts))
                cpu[label] += time.process_time() - t
                macs[label] = (np.array(a.mac), a.mac_mean) if a.valid else (None, float("nan"))
            diffs = []
            for label, _ in OPTIONS[1:]:
                d = (float(np.max(np.abs(macs[label][0] - macs["defaults"][0])))
                     if macs[label][0] is not None and macs["defaults"][0] is not None else float("nan"))
                worst[label] = max(worst[label], d) if d == d else worst[label]
                diffs.append(d)
            print(f"{name + ' ' + ' '.join(over):52s} {method:7s} "
                  + " ".join(f"{macs[label][1]:10.6f}" for label, _ in OPTIONS)
                  + "  " + ", ".join(f"{d:.1e}" for d in diffs), flush=True)
    print("largest |dMAC|: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    print("estimate CPU: " + ", ".join(f"{k} {v:.2f} s" for k, v in cpu.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
