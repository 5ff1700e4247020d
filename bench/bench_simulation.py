"""Benchmark: wall time of one default simulated pass (4 monitoring vehicles, 2 trucks, ~6.35 s), per kernel.

    .venv/bin/python bench/bench_simulation.py [--repeat N] [--passes N] [--processes N] [--set KEY=VALUE ...]

In one run, for the compiled kernel (numba) and the numpy path, which is the pre-change per-step
reference (``BRIDGE_MONITOR_KERNEL=numpy``):

- the first pass in this process (numba: its import and the cached machine code loaded, or compiled
  when the cache is empty), then the median and best of N warm ``simulate()`` calls and of N warm
  ``integrate()`` calls alone (the coupled Newmark solve), with the numpy/numba ratios;
- ``--passes``: that many full simulations of distinct scenarios (``sensors.noise_seed`` k, road
  ``GD1`` .. ``ST3`` in turn, so nothing is shared between them but the cached eigen-analysis), serial
  wall time with the compiled kernel;
- ``--parts``: best CPU time of the compiled kernel's pieces on the default pass (the step loop with
  given mode shapes, with the shapes computed in it, the same into fresh output arrays, the shapes
  alone, the road spline, the initial state);
- ``--processes``: whole-process wall time of ``bridge-monitor simulate`` per kernel (the best of N);
  the first numba one after clearing the kernel's on-disk cache (compilation included) is printed apart.

``--set`` overrides the timed pass's scenario (``intact``), e.g. ``--set convoy.monitoring.unsprung.mass=40`` for
quarter-car monitoring vehicles (the ``--passes`` and ``--processes`` runs keep their own scenarios).

One core for the numpy path: its batched linear algebra is pinned to one thread.
"""

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

from bridge_monitor.simulation import interaction, modes_for, simulate  # noqa: E402
from bridge_monitor.simulation.road import make_profile  # noqa: E402
from bridge_monitor.simulation.scenario import NAMED_PROFILES, load_scenario  # noqa: E402
from bridge_monitor.simulation.simulator import pass_steps  # noqa: E402
from bridge_monitor.simulation.vehicles import convoy_for  # noqa: E402

KERNELS = ("numba", "numpy")


def _timed(fn, repeat: int) -> tuple[float, float, float]:
    """Median and best wall time, best CPU time (less sensitive to other processes on shared cores) [s]."""
    times, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(times), min(times), min(cpu)


def _integrate_call(sc):
    """integrate() of the scenario's pass with its inputs prepared (what simulate() passes it)."""
    modes, convoy, dt = modes_for(sc), convoy_for(sc), sc["simulation.dt"]
    motion = interaction.convoy_motion(pass_steps(sc, convoy), dt, sc["convoy.speed"])
    road = make_profile(sc["road.profile"], convoy.rear_offset - 1.0, motion.position[-1] + convoy.front_offset + 1.0)
    return lambda: interaction.integrate(modes, convoy, road, motion, sc.bridge_start, dt)


def _parts(sc, repeat: int) -> None:
    """Best CPU time of the compiled kernel's pieces (its arrays prepared as integrate() does)."""
    import numpy as np

    from bridge_monitor.simulation import _kernel

    modes, convoy, dt = modes_for(sc), convoy_for(sc), sc["simulation.dt"]
    motion = interaction.convoy_motion(pass_steps(sc, convoy), dt, sc["convoy.speed"])
    road = make_profile(sc["road.profile"], convoy.rear_offset - 1.0, motion.position[-1] + convoy.front_offset + 1.0)
    x = np.ascontiguousarray(motion.position[:, None] + convoy.axle_offset[None, :] - sc.bridge_start)
    table = interaction._span_table(modes)
    nm, n = modes.count, modes.count + convoy.dof_count
    b, bp = np.empty((*x.shape, nm)), np.empty((*x.shape, nm))
    _kernel.mode_values(x, *table, b, bp)
    r, rp = interaction._road_values(road, x + sc.bridge_start, _kernel)
    mass = np.concatenate([np.ones(nm), convoy.dof_mass])
    states = np.zeros((len(x), 3 * n))
    states[0] = interaction._initial_state(modes, convoy, b, bp, r, rp, motion, mass)
    omega = np.asarray(modes.omega, dtype=float)
    rest = (r, rp, np.asarray(motion.speed, dtype=float), omega, 2 * modes.damping_ratio * omega, convoy.dof_mass,
            convoy.axle_stiffness, convoy.axle_damping, convoy.axle_static_load, np.ascontiguousarray(convoy.axle_dofs),
            convoy.link_stiffness, convoy.link_damping, convoy.has_links,
            float(dt), interaction.BETA, interaction.GAMMA)
    scratch = np.empty((1, x.shape[1], nm))

    def fresh():
        out = np.empty_like(states)
        out[0] = states[0]
        _kernel.newmark(out, (x, *table), np.empty_like(b), scratch, *rest)

    pieces = {
        "step loop, shapes given": lambda: _kernel.newmark(states, None, b, bp, *rest),
        "step loop computing the shapes": lambda: _kernel.newmark(states, (x, *table), b, scratch, *rest),
        "same, fresh output arrays": fresh,
        "mode shapes alone": lambda: _kernel.mode_values(x, *table, b, bp),
        "road spline": lambda: interaction._road_values(road, x + sc.bridge_start, _kernel),
        "initial state (numpy)": lambda: interaction._initial_state(modes, convoy, b, bp, r, rp, motion, mass),
    }
    for name, fn in pieces.items():
        print(f"compiled kernel part: {name:32s} best CPU {_timed(fn, repeat)[2] * 1e3:6.2f} ms")


def _process_time(kernel: str) -> float:
    env = dict(os.environ, **{interaction.KERNEL_ENV: kernel})
    cli = Path(sys.executable).with_name("bridge-monitor")
    t0 = time.perf_counter()
    subprocess.run([str(cli), "simulate"], env=env, check=True, stdout=subprocess.DEVNULL, timeout=600)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="warm calls per kernel (default 20)")
    ap.add_argument("--passes", type=int, default=0, help="also time this many distinct full simulations")
    ap.add_argument("--parts", action="store_true", help="also time the compiled kernel's pieces")
    ap.add_argument("--processes", type=int, default=0, help="also time N whole `bridge-monitor simulate` processes")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override of the timed pass's scenario (intact), repeatable")
    args = ap.parse_args()
    sc = load_scenario("intact", args.set)
    rows = {}
    for kernel in KERNELS:
        os.environ[interaction.KERNEL_ENV] = kernel
        t0 = time.perf_counter()
        res = simulate(sc)
        first = time.perf_counter() - t0
        rows[kernel] = (first, _timed(lambda: simulate(sc), args.repeat), _timed(_integrate_call(sc), args.repeat))
    physical = float(res.truth.times[-1])
    print(f"{'pass with ' + ' '.join(args.set) if args.set else 'default pass'}: {physical:.2f} s physical, "
          f"{len(res.response.displacement)} Newmark steps, {res.convoy.dof_count} vehicle DOFs, "
          f"{res.pass_data.vehicle_count} monitoring vehicles + 2 trucks; {args.repeat} warm calls each")
    labels = {"numba": "numba kernel", "numpy": "numpy (reference)"}
    for kernel, (first, (med, best, cpu), (imed, ibest, icpu)) in rows.items():
        print(f"{labels[kernel]:18s} first pass {first * 1e3:7.1f} ms | simulate median {med * 1e3:6.1f}, "
              f"best {best * 1e3:6.1f}, best CPU {cpu * 1e3:6.1f} ms ({physical / med:.0f}x real time) | "
              f"integrate median {imed * 1e3:6.1f}, best {ibest * 1e3:6.1f}, best CPU {icpu * 1e3:6.1f} ms")
    new, ref = rows["numba"], rows["numpy"]
    for i, what in ((1, "simulate"), (2, "integrate")):
        pairs = zip(("median", "best", "best CPU"), ref[i], new[i], strict=True)
        ratios = ", ".join(f"{label} {r / n:.1f}x" for label, r, n in pairs)
        print(f"ratio numpy/numba, {what}: {ratios}")
    if args.parts:
        _parts(sc, args.repeat)
    if args.passes:
        os.environ[interaction.KERNEL_ENV] = "numba"
        profiles = [p for p in NAMED_PROFILES if p != "smooth"]
        t0 = time.perf_counter()
        for k in range(args.passes):
            overrides = [f"sensors.noise_seed={k}", f"road.profile={profiles[k % len(profiles)]}"]
            simulate(load_scenario("realistic", overrides))
        wall = time.perf_counter() - t0
        print(f"{args.passes} distinct full simulations (realistic, seed and road per pass), numba, serial: "
              f"{wall:.2f} s ({wall / args.passes * 1e3:.1f} ms per pass)")
    if args.processes:
        for cached in Path(interaction.__file__).with_name("__pycache__").glob("_kernel.*.nb[ic]"):
            cached.unlink()
        print(f"whole process `bridge-monitor simulate`, numba, empty kernel cache: {_process_time('numba'):.2f} s")
        for kernel in KERNELS:
            times = [_process_time(kernel) for _ in range(args.processes)]
            print(f"whole process `bridge-monitor simulate`, {kernel}: best {min(times):.2f} s, "
                  f"median {statistics.median(times):.2f} s of {args.processes}")


if __name__ == "__main__":
    main()
