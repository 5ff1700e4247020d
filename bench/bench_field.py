"""Benchmark of the field and frequency estimators: one pass (prepare + run) on a fresh estimator, against robust.

Run: python bench/bench_field.py [--scenario S] [--set KEY=VALUE ...] [--repeats N] [--profile K]
``--profile K`` adds a cProfile of the field method's passes: the K functions with the most cumulative time
and the share of the count fit (``synchronisation.fit_crop``), the scale stages (``locate``) and the final
robust stage. Single core (OMP_NUM_THREADS=1 etc. are set before numpy is imported).
Target (issue 21): one pass <= 100 ms.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import os
import pstats
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from bridge_monitor.estimation import methods  # noqa: E402
from bridge_monitor.estimation.field.scale import scale_search  # noqa: E402
from bridge_monitor.simulation import simulate  # noqa: E402
from bridge_monitor.simulation.scenario import load_scenario  # noqa: E402


def one_pass(p, config, repeats: int) -> tuple[float, float, float, float]:
    """(median, min) wall time and (median) CPU time [s] of prepare + run on a fresh estimator, and the MAC.

    CPU time is given beside wall time because the machine is shared: under load the wall time is
    mostly waiting for a core."""
    methods.create(config).run(p)  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        a = methods.create(config).run(p)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.min(wall)), float(np.median(cpu)), a.mac_mean


def search_time(p, config, repeats: int) -> tuple[float, float]:
    """(min, median) CPU time [s] of the coarse scale search alone, vehicle 2 against vehicle 1."""
    est = methods.create(dataclasses.replace(config, method="field"))
    wide = est._wide_estimator(p)
    ready = wide.ready(p)  # as FieldEstimator.run: the pass with its missing samples filled, prepared
    if not isinstance(ready, tuple) or wide._prepared is None:
        raise SystemExit(f"the pass cannot be assessed: {getattr(ready, 'reason', ready)}")
    filled, pp = ready[0], wide._prepared
    u = wide.step1(filled, pp).u
    start = pp.sync.bridge_start
    x = [v.x + start for v in pp.vehicles]
    cpu = []
    for _ in range(repeats):
        c0 = time.process_time()
        scale_search(x[0], u[0], x[1], u[1])
        cpu.append(time.process_time() - c0)
    return float(np.min(cpu)), float(np.median(cpu))


def profile(p, config, repeats: int, top: int) -> None:
    """cProfile of ``repeats`` field passes: the shares of the main stages and the ``top`` cumulative functions."""
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(repeats):
        methods.create(config).run(p)
    pr.disable()
    stats = pstats.Stats(pr)
    total = max(v[3] for v in stats.stats.values())  # type: ignore[attr-defined]
    stages = {"count fit (fit_crop)": "fit_crop", "scale stages (locate)": "locate",
              "coarse search (scale_search)": "scale_search", "fine fit (align_follower)": "align_follower",
              "final robust stage (RobustEstimator.run)": "run"}
    for label, name in stages.items():
        cum = sum(v[3] for (f, _, fn), v in stats.stats.items()  # type: ignore[attr-defined]
                  if fn == name and (name != "run" or f.endswith("robust/method.py")))
        print(f"  {label}: {cum / total * 100:.0f} % of the profiled time")
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("cumulative").print_stats(top)
    print(out.getvalue())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="intact")
    ap.add_argument("--set", action="append", default=[], help="scenario override key=value")
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--profile", type=int, default=0, metavar="K", help="also profile the field method (top K)")
    args = ap.parse_args()
    sc = load_scenario(args.scenario).with_overrides(args.set)
    p = simulate(sc).pass_data
    for method in ("robust", "field", "frequency"):
        med, low, cpu, m = one_pass(p, dataclasses.replace(sc.estimator_config(), method=method), args.repeats)
        print(f"one pass, {method} ({args.scenario} {' '.join(args.set)}): wall median {med * 1e3:.1f} ms, "
              f"min {low * 1e3:.1f} ms, CPU median {cpu * 1e3:.1f} ms (target <= 100 ms); mac_mean {m:.4f}; "
              f"load average {os.getloadavg()[0]:.1f}")
    low, med = search_time(p, sc.estimator_config(), args.repeats)
    print(f"coarse scale search alone (vehicle 2 against 1): CPU min {low * 1e3:.1f} ms, median {med * 1e3:.1f} ms")
    if args.profile:
        profile(p, dataclasses.replace(sc.estimator_config(), method="field"), args.repeats, args.profile)


if __name__ == "__main__":
    main()
