"""Benchmark: wall time of one default simulated pass (4 monitoring vehicles, 2 trucks, ~6.35 s).

    .venv/bin/python bench/bench_simulation.py [--repeat N]

Prints the cold first pass (eigen-analysis and road synthesis included), then the median
and best of N warm passes, and the speed-up over real time. One core: the batched numpy
linear algebra is pinned to one thread.
"""

import argparse
import os
import statistics
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

from bridge_monitor.scenario import load_scenario  # noqa: E402
from bridge_monitor.simulation import simulate  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    sc = load_scenario("intact")
    t0 = time.perf_counter()
    res = simulate(sc)
    cold = time.perf_counter() - t0
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        simulate(sc)
        times.append(time.perf_counter() - t0)
    physical = float(res.truth.times[-1])
    med = statistics.median(times)
    print(f"default pass: {physical:.2f} s physical, {len(res.response.displacement)} Newmark steps, "
          f"{res.pass_data.vehicle_count} monitoring vehicles + 2 trucks")
    print(f"cold first pass: {cold * 1e3:.1f} ms")
    print(f"warm pass: median {med * 1e3:.1f} ms, best {min(times) * 1e3:.1f} ms over {args.repeat} "
          f"({physical / med:.0f}x real time)")


if __name__ == "__main__":
    main()
