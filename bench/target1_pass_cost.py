"""CPU per pass of robust, field and frequency (field stages) on target-1 passes, per position solver.

    .venv/bin/python bench/target1_pass_cost.py [--passes 5] [--rounds 3] [--solvers full,warm]

Target 1 of issue 21: datasheet sensors, 2e-3 wheel-circumference errors, +-10 % speed between passes, 2 cm
lateral offsets (``frequency_statistic.TARGET1``); one simulation, passes 1..N of it. Every configuration runs
every pass in each round, alternating, so that a load change hits all of them alike. Printed per method and
solver: the median and least CPU per pass and the pass MACs, then per solver the largest |mac_mean| difference
from the first solver's (a non-unique LP optimum lets two solvers return different splines).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from frequency_statistic import TARGET1

from bridge_monitor.estimation import methods
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.studies.bound import lateral_overrides

METHODS = ("robust", "field", "frequency")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--solvers", default="full,warm", help="position_solver values, comma-separated")
    args = ap.parse_args()
    solvers = args.solvers.split(",")
    sc = load_scenario("intact", lateral_overrides(0.02, TARGET1))
    res = simulate(sc.with_overrides({"sensors.noise_seed": 1}))
    passes = [res.result_for_seed(s).pass_data for s in range(1, args.passes + 1)]
    base = sc.estimator_config()
    configs = {}
    for method in METHODS:
        for solver in solvers:
            c = dataclasses.replace(base, method=method, position_solver=solver)
            configs[method, solver] = c.with_settings({"frequency.stages": "field"}) if method == "frequency" else c
    cpu: dict = {k: [] for k in configs}
    macs: dict = {k: [0.0] * len(passes) for k in configs}
    for _ in range(args.rounds):
        for i, p in enumerate(passes):
            for k, c in configs.items():
                t = time.process_time()
                a = methods.create(c).run(p)
                cpu[k].append(time.process_time() - t)
                macs[k][i] = a.mac_mean if a.valid else float("nan")
    print(f"{len(passes)} target-1 passes x {args.rounds} rounds; load average {os.getloadavg()[0]:.1f} at the end")
    for (method, solver), times in cpu.items():
        label = "frequency (field stages)" if method == "frequency" else method
        listed = " ".join(f"{m:.6f}" for m in macs[method, solver])
        print(f"{label:25s} {solver:10s} CPU per pass median {np.median(times) * 1e3:6.1f} ms, least "
              f"{min(times) * 1e3:6.1f} ms (target <= 100 ms); mac_mean {listed}")
    for method in METHODS:
        for solver in solvers[1:]:
            d = np.nanmax(np.abs(np.subtract(macs[method, solver], macs[method, solvers[0]])))
            print(f"{method}: largest |mac_mean({solver}) - mac_mean({solvers[0]})| {d:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
