"""``bridge-monitor baseline build``: learn mode shapes and a MAC threshold from healthy passes.

The passes come from a simulation, from bags carrying the project's metadata, or, with ``--route``, from
bags of any rosbag2 writer: every crossing of one bridge (``--bridge``, ``--out``) or of each bridge of the
route (``--out-dir``, one ``<bridge id>.json`` each). Also the helpers ``assess`` shares: drawing N noisy
passes of one simulation, reading bags, estimating a list of passes with a progress bar on a terminal.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from datetime import datetime, timezone
from typing import TYPE_CHECKING

import numpy as np

from bridge_monitor import __version__
from bridge_monitor.cli import route_bags
from bridge_monitor.cli.common import add_scenario_arguments, print_json, scenario_from_args
from bridge_monitor.cli.estimation_args import add_estimation_arguments, resolve
from bridge_monitor.cli.estimation_args import config as estimation_config
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import methods

if TYPE_CHECKING:
    from bridge_monitor.pass_data import PassData
    from bridge_monitor.route import Bridge, Route

#: A progress bar is drawn (on a terminal) from this many passes on.
PROGRESS_FROM = 20

#: estimate_all starts worker processes only when a pass (the second) takes at least this much CPU [s]
#: (constant-speed paper passes take ~10 ms, and two workers made a 200-pass build slower: docs/measured_figures.md).
POOL_FROM_S = 0.05


def register(sub) -> None:
    p = sub.add_parser("baseline", help="learn a baseline (mode shapes, MAC threshold) from healthy passes")
    bsub = p.add_subparsers(dest="baseline_command", required=True, metavar="ACTION")
    b = bsub.add_parser("build", help="estimate healthy passes and store their mean shapes and MAC distribution")
    b.add_argument("bags", nargs="*", metavar="BAG", help="rosbag2 bag(s) with healthy passes")
    b.add_argument("--simulate", action="store_true", help="simulate the scenario and draw --passes noisy passes")
    add_scenario_arguments(b)
    b.add_argument("--passes", type=int, metavar="N", help="simulated passes (consecutive sensors.noise_seed)")
    b.add_argument("--out", metavar="FILE.json", help="where to write the baseline (one bridge)")
    b.add_argument("--out-dir", metavar="DIR", help="with --route: write one <bridge id>.json per bridge of the "
                                                     "route into DIR (created if missing)")
    b.add_argument("--bridge", metavar="ID", help="with --route: the bridge whose crossings to learn from "
                                                  "(default: the route's only bridge)")
    b.add_argument("--false-alarm", type=float, default=0.05, metavar="RATE",
                   help="false-alarm rate of the per-pass threshold (default 0.05)")
    b.add_argument("--method", choices=methods.names(), default=None,
                   help="estimation method (default: with --simulate the one for the scenario's sensors, paper for the "
                        "paper's and robust or field for real ones, README 'Which method'; paper for bags): "
                        + ", ".join(methods.names()))
    b.add_argument("--pairing", choices=("index", "best"), default=None, help="mode pairing (default index)")
    add_condition_arguments(b)
    add_estimation_arguments(b)
    route_bags.add_arguments(b, "route file: learn from every crossing of its bridge(s) in BAGs recorded by any "
                                "rosbag2 writer (no metadata needed; see --topic-map, --frame)")
    b.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="estimate the passes in N worker processes (default: all cores; passes of under "
                        f"{POOL_FROM_S * 1e3:.0f} ms CPU stay in this process; the baseline is the same)")
    b.add_argument("--json", action="store_true", help="print what was stored as JSON")
    b.set_defaults(func=run)


def progress(iterable, total: int, desc: str):
    """``iterable`` with a tqdm bar on stderr when stderr is a terminal and there are many passes."""
    if total < PROGRESS_FROM or not sys.stderr.isatty():
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit="pass", file=sys.stderr, leave=False)


def check_pass_count(n) -> int:
    if n is None or n < 1:
        raise BridgeMonitorError(f"--passes must be a positive integer, got {n}")
    return n


def simulated_passes(result, n: int, conditions: list | None = None):
    """The simulated pass and n - 1 more with consecutive noise seeds (as ``simulate --out --passes``).

    With ``conditions``, each pass's Conditions (measured speed, the simulation's temperature and truck mass:
    ``simulated_conditions``) is appended to it as the pass is yielded."""
    from bridge_monitor.estimation.conditions import pass_conditions
    from bridge_monitor.simulation import varies_per_pass

    seed = result.scenario["sensors.noise_seed"]
    drawn = conditions is not None and varies_per_pass(result.scenario)
    for k in range(n):  # numbered 0..n-1, so a warning or a report names the pass (its seed is seed + k)
        # a world drawn per pass: its own simulation (what pass_for_seed gives), kept for its conditions
        r = result.result_for_seed(seed + k) if drawn else result
        p = dataclasses.replace(r.pass_data if drawn else result.pass_for_seed(seed + k), sequence=k)
        if conditions is not None:
            known = simulated_conditions(r)
            conditions.append(pass_conditions(p, known.temperature, known.truck_mass))
        yield p


def simulated_conditions(result):
    """The temperature [degC] and mean truck mass [kg] a simulated pass was driven under (``Conditions``;
    truck mass None without trucks). Its speed is measured from the pass (``conditions.convoy_speed``)."""
    return _known_conditions(result.conditions, result.scenario)


def _known_conditions(drawn, scenario, temperature: bool = True, truck_mass: bool = True):
    """``Conditions`` of a ``simulation.PassConditions`` (None: none known), keeping the ones asked for."""
    from bridge_monitor.estimation.conditions import Conditions

    if drawn is None:
        return Conditions()
    mass = float(np.mean([t.mass for t in drawn.trucks])) if scenario["convoy.trucks.enabled"] else None
    return Conditions(None, float(drawn.temperature) if temperature else None, mass if truck_mass else None)


def bag_scenario(path):
    """The full scenario a bag written by the project stores (it stores the keys that differ from the
    defaults), or None."""
    from bridge_monitor.errors import ScenarioError
    from bridge_monitor.rosbag_io import open_bag
    from bridge_monitor.rosbag_io.writer import KEY_SCENARIO
    from bridge_monitor.simulation.scenario import load_scenario, yaml_load

    text = open_bag(path).custom.get(KEY_SCENARIO)
    try:
        return load_scenario(yaml_load(text, f"bag {path} scenario")) if text else None
    except ScenarioError:
        return None


def bag_conditions(path):
    """The temperature and truck mass of a bag's passes from its scenario, where they are the same for every
    pass (no ``passes.*`` spread of them); unknown otherwise and for bags without a scenario."""
    from bridge_monitor.simulation.passes import pass_conditions

    sc = bag_scenario(path)
    if sc is None:
        return _known_conditions(None, sc)
    return _known_conditions(pass_conditions(sc), sc, sc["passes.temperature.spread"] == 0,
                             sc["passes.truck_mass_spread"] == 0)


def given_conditions(args, known=None):
    """``known`` (Conditions; None: none known) with what the user gave (``--temperature``, ``--truck-mass``)
    in place of its temperature and truck mass."""
    from bridge_monitor.estimation.conditions import Conditions

    t, m = getattr(args, "temperature", None), getattr(args, "truck_mass", None)
    known = known or Conditions()
    return dataclasses.replace(known, temperature=known.temperature if t is None else t,
                               truck_mass=known.truck_mass if m is None else m)


def add_condition_arguments(p) -> None:
    """``--temperature`` and ``--truck-mass``: conditions the convoy's sensors do not measure."""
    p.add_argument("--temperature", type=float, metavar="DEGC",
                   help="bridge temperature of the passes [degC] (default: from the simulation or the bag's scenario, "
                        "else unknown: not checked)")
    p.add_argument("--truck-mass", type=float, metavar="KG",
                   help="mean mass of the convoy's trucks [kg] (default: from the simulation or the bag's scenario, "
                        "else unknown: not checked)")


def bag_passes(paths, config=None, conditions: list | None = None) -> list:
    """Every complete pass of the bags, cut as the sync node with the estimator's ``config`` (None: defaults)
    would; refused crossings are warned about on stderr. With ``conditions``, each pass's bag's
    Conditions (measured speed, ``bag_conditions``) is appended."""
    from bridge_monitor.estimation.conditions import pass_conditions
    from bridge_monitor.rosbag_io import read_passes

    passes = []
    for path in paths:
        got = read_passes(path, warn=lambda msg: print(f"bridge-monitor: warning: {msg}", file=sys.stderr),
                          estimator_config=config)
        passes.extend(got)
        if conditions is not None and got:
            known = bag_conditions(path)
            conditions.extend(pass_conditions(p, known.temperature, known.truck_mass) for p in got)
    return passes


def estimate_all(estimator, passes, total: int, desc: str = "estimating", jobs: int = 1) -> list:
    """Assessments of every pass, in order (the noise-independent work is shared by passes with equal stamps).

    ``jobs`` > 1 estimates them in that many worker processes, each with its own copy of ``estimator`` (its
    state is only that shared work, so the results are the same as in one process), unless the second pass took
    less than POOL_FROM_S of CPU: then the start-up of the workers and the passes' transfer to them cost more
    than they save. The first two passes are estimated here (the first does the shared work, which forked workers
    inherit). The passes are produced here, at most 2 x jobs ahead of the results."""
    from itertools import islice

    stream = iter(progress(passes, total, desc))
    results = [estimator.run(p) for p in islice(stream, 1)]  # the shared work
    t = time.process_time()
    results += [estimator.run(p) for p in islice(stream, 1)]
    if jobs <= 1 or total <= len(results) or time.process_time() - t < POOL_FROM_S:
        return results + [estimator.run(p) for p in stream]
    import multiprocessing
    from collections import deque
    from concurrent.futures import ProcessPoolExecutor

    # fork: a worker starts in milliseconds with the estimator (and the imported methods) already in place
    ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, total - len(results)), mp_context=ctx,
                             initializer=_set_worker_estimator, initargs=(estimator,)) as pool:
        pending: deque = deque()
        for p in stream:
            pending.append(pool.submit(_worker_run, p))
            if len(pending) >= 2 * jobs:
                results.append(pending.popleft().result())
        results += [f.result() for f in pending]
    return results


_worker_estimator = None  # the estimator of an estimate_all worker process


def _set_worker_estimator(estimator) -> None:
    global _worker_estimator
    _worker_estimator = estimator


def _worker_run(pass_data):
    assert _worker_estimator is not None
    return _worker_estimator.run(pass_data)


def _bag_sources(paths) -> list[dict]:
    out = []
    for path in paths:
        sc = bag_scenario(path)
        out.append({"bag": str(path), "scenario": sc.to_dict() if sc is not None else None})
    return out


def _inputs(args, config=None, conditions: list | None = None):
    """(passes iterable, count, description dict) for --simulate or BAGs; each pass's Conditions are
    appended to ``conditions`` as it is yielded."""
    if args.simulate == bool(args.bags):
        raise BridgeMonitorError("give either --simulate --passes N or BAG paths")
    if args.simulate:
        from bridge_monitor.simulation import simulate

        n = check_pass_count(args.passes)
        sc = scenario_from_args(args)
        result = simulate(sc)
        seed = sc["sensors.noise_seed"]
        info = {"source": "simulated", "scenario": sc.to_dict(), "noise_seeds": [seed, seed + n - 1]}
        return simulated_passes(result, n, conditions), n, info, sc["bridge.length"]
    if args.passes is not None:
        raise BridgeMonitorError("--passes is for --simulate; bags give their recorded passes")
    passes = bag_passes(args.bags, config, conditions)
    lengths = {p.bridge_length for p in passes}
    if len(lengths) > 1:
        raise BridgeMonitorError(f"the bags' passes are over bridges of different lengths: {sorted(lengths)} m")
    return passes, len(passes), {"source": "bags", "bags": _bag_sources(args.bags)}, passes[0].bridge_length


def _check_outputs(args) -> None:
    """--out for one baseline, --out-dir (with --route) for one per bridge; --route reads bags only."""
    route_bags.check_arguments(args)
    if not args.route:
        if args.out_dir or args.bridge:
            raise BridgeMonitorError("--out-dir and --bridge need --route")
        if not args.out:
            raise BridgeMonitorError("give --out FILE.json")
        return
    if args.simulate or args.passes is not None:
        raise BridgeMonitorError("--route reads the crossings of BAGs: --simulate and --passes do not apply")
    if not args.bags:
        raise BridgeMonitorError("--route needs one or more BAG paths (a bag folder, a .mcap file or a folder of bags)")
    if bool(args.out) == bool(args.out_dir):
        raise BridgeMonitorError("give --out FILE.json (one bridge) or --out-dir DIR (every bridge of the route)")


def _route_passes(args, config) -> tuple[Route, list[Bridge], dict[str, list[PassData]], list]:
    """(route, bridges to learn, {bridge id: its complete crossings}, bag paths) of ``--route``: every bag read
    once through ``route_bags`` (the reader of ``assess --route``); a bridge without a crossing is an error."""
    from bridge_monitor.rosbag_io.reader import bag_paths
    from bridge_monitor.route import load_route

    route = load_route(args.route)
    if args.bridge:
        bridges = [route.bridge(args.bridge)]
    elif args.out and len(route.bridges) > 1:
        raise BridgeMonitorError(f"route {route.name!r} has {len(route.bridges)} bridges "
                                 f"({', '.join(b.id for b in route.bridges)}): give --bridge ID, or --out-dir DIR "
                                 "for one baseline each")
    else:
        bridges = list(route.bridges)
    reader = route_bags.RouteBags(args, route, config)
    paths = [p for b in args.bags for p in bag_paths(b)]
    passes: dict[str, list[PassData]] = {b.id: [] for b in bridges}
    refused: dict[str, list] = {b.id: [] for b in bridges}
    for path in paths:
        res = reader.read(path)
        for p in res.passes:
            if p.bridge_id in passes:
                passes[p.bridge_id].append(p)
        for o in res.refused:
            if o.bridge_id in refused:
                route_bags.warn(f"{path}: bridge {o.bridge_id} pass {o.sequence} refused: {o.reason}")
                refused[o.bridge_id].append(o.reason)
    for b in bridges:
        if not passes[b.id]:
            why = f" (first refusal: {refused[b.id][0]})" if refused[b.id] else ""
            raise BridgeMonitorError(f"no complete crossing of bridge {b.id} of route {route.name!r} in "
                                     f"{', '.join(map(str, paths))}{why}")
    return route, bridges, passes, paths


def _learn(args, config, passes, n: int, info: dict, length: float, modes: int | None = None, what: str = "",
           conditions: list | None = None):
    """(learned baseline, valid count, invalid count) of ``passes``; ``modes``: the count the route expects;
    ``conditions``: each pass's Conditions (filled as the passes are read), completed by --temperature and
    --truck-mass."""
    from bridge_monitor.estimation.baseline import learn_baseline

    results = estimate_all(methods.create(config), passes, n, f"healthy passes{what}", args.jobs)
    bad = [a for a in results if not a.valid]
    for a in bad[:5]:
        print(f"bridge-monitor: warning:{what} pass {a.sequence} skipped: {a.reason}", file=sys.stderr)
    good = [a for a in results if a.valid]
    if modes is not None and good and len(good[0].mac) != modes:
        raise BridgeMonitorError(f"bridge{what}: the route expects {modes} modes, the passes give {len(good[0].mac)} "
                                 "(the convoy's fixed points)")
    info = info | {"package_version": __version__,
                   "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   "estimator_config": dataclasses.asdict(config) | {"settings": dict(config.settings)}}
    known = None if conditions is None else [given_conditions(args, c) for c in conditions]
    base = learn_baseline(results, length, args.false_alarm, args.pairing, config.method, info, known)
    return base, len(good), len(bad)


def _summary(base, out, ident: str, valid: int, invalid: int, t0: float) -> dict:
    macs = base.healthy_macs
    est = base.info["threshold_estimator"]
    return {"out": str(out), "id": ident, "valid_passes": valid, "invalid_passes": invalid,
            "held_out_passes": len(macs),
            "threshold": base.threshold, "false_alarm": base.false_alarm, "order_statistic_k": est["k"],
            "expected_false_alarm": est["expected_false_alarm"],
            "healthy_mac": {"median": float(np.median(macs)), "p05": float(np.quantile(macs, 0.05)),
                            "p95": float(np.quantile(macs, 0.95))},
            "conditions": base.conditions.to_dict() if base.conditions else {},
            "speed_bands": _bands(base),
            "frequency": base.frequency.to_dict() if base.frequency else None,
            "wall_time_s": time.perf_counter() - t0}


def _bands(base) -> list[dict]:
    """``comparable.band_report`` of a baseline that stores each healthy MAC's speed; [] otherwise."""
    from bridge_monitor.estimation import comparable

    speeds = base.healthy_speeds
    return [] if speeds is None else comparable.band_report(base.healthy_macs, speeds, base.threshold_at)


def _print_summary(doc: dict, base) -> None:
    h, est = doc["healthy_mac"], base.info["threshold_estimator"]
    n = doc["held_out_passes"]
    where = f" for bridge {doc['bridge_id']}" if "bridge_id" in doc else ""
    print(f"baseline {doc['out']} (id {doc['id']}){where}: {doc['valid_passes']} valid healthy passes "
          f"({doc['invalid_passes']} invalid)")
    print(f"  threshold {base.threshold:.4f} at false alarm {base.false_alarm:g} "
          f"(order statistic {est['k']} of {n}: expected false alarm {est['expected_false_alarm']:.4f})")
    print(f"  held-out healthy MAC ({n} passes): median {h['median']:.4f}, "
          f"5-95 % {h['p05']:.4f}..{h['p95']:.4f}")
    if base.frequency is not None:  # the frequency method's statistic (estimation/modal_frequency.py)
        from bridge_monitor.estimation.modal_frequency import share_fits, single_pass_rule

        f = base.frequency
        print(f"  healthy f1: median {np.median(f.frequencies_hz):.3f} Hz, range {f.frequencies_hz.min():.3f}.."
              f"{f.frequencies_hz.max():.3f} Hz over {len(f.frequencies_hz)} passes")
        print(f"  one pass by its f1: {single_pass_rule(f)}")
        why = share_fits(f.frequencies_hz)
        print(f"  several passes: {why}" if why else "  several passes by their energy share" if f.shares is not None
              else "  several passes by their f1 (a healthy pass without an energy share)")
    print("  covers (a pass outside is 'undetermined'):")
    for line in base.conditions.lines() if base.conditions else []:
        print(f"    {line}")
    if doc["speed_bands"]:
        print("  per speed band (held-out MACs; a pass at the band's median speed is judged by):")
    for band in doc["speed_bands"]:
        t = f"threshold {band['threshold']:.4f}" if band["threshold"] is not None else band["threshold_reason"]
        sides = " and ".join(str(k) for k in band["decision_sides"])
        print(f"    {band['speed_min_mps']:.2f}-{band['speed_max_mps']:.2f} m/s: {band['healthy_macs']} MACs, median "
              f"{band['median_mac']:.5f}; {t}; decision against {sides} healthy MACs "
              f"({'slower and faster side' if len(band['decision_sides']) == 2 else 'both sides'})")


def _run_route(args, config, t0: float) -> int:
    """One learned baseline per bridge (all learned before any is written: nothing half-written)."""
    from pathlib import Path

    from bridge_monitor.estimation.baseline import save_learned_baseline
    from bridge_monitor.estimation.conditions import pass_conditions

    route, bridges, passes, paths = _route_passes(args, config)
    sources = {"source": "bags", "bags": _bag_sources(paths), "route": route.name}
    learned = []
    for b in bridges:
        ps = passes[b.id]
        info = sources | {"bridge_id": b.id}
        measured = [pass_conditions(p) for p in ps]  # the speed of each crossing; temperature, trucks: the CLI's
        learned.append((b, *_learn(args, config, ps, len(ps), info, b.length, b.modes, f" {b.id}", measured)))
    if args.out_dir:
        folder = Path(args.out_dir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BridgeMonitorError(f"cannot create --out-dir {folder}: {exc.strerror or exc}") from None
    docs = []
    for b, base, valid, invalid in learned:
        out = folder / f"{b.id}.json" if args.out_dir else Path(args.out)
        ident = save_learned_baseline(base, out)
        docs.append((_summary(base, out, ident, valid, invalid, t0) | {"bridge_id": b.id}, base))
    if args.json:
        print_json(docs[0][0] if args.out else {"route": route.name, "out_dir": str(args.out_dir),
                                                "baselines": [d for d, _ in docs]})
        return 0
    for doc, base in docs:
        _print_summary(doc, base)
    print(f"  built in {time.perf_counter() - t0:.1f} s")
    return 0


def run(args) -> int:
    from bridge_monitor.estimation.baseline import save_learned_baseline

    if not 0.0 < args.false_alarm < 1.0:
        raise BridgeMonitorError(f"--false-alarm must lie in (0, 1), got {args.false_alarm}")
    if args.jobs is None:
        from bridge_monitor.workers import default_jobs

        args.jobs = default_jobs()
    if args.jobs < 1:
        raise BridgeMonitorError(f"--jobs must be a positive integer, got {args.jobs}")
    _check_outputs(args)
    t0 = time.perf_counter()
    resolve(args, scenario_from_args(args) if args.simulate else None)  # every estimator setting given
    if args.threshold is not None:
        raise BridgeMonitorError("baseline build learns the threshold: do not give --estimation threshold")
    args.pairing = args.pairing or "index"
    config = estimation_config(args, args.method, args.pairing)
    if args.route:
        return _run_route(args, config, t0)
    conditions: list = []
    passes, n, info, length = _inputs(args, config, conditions)
    base, valid, invalid = _learn(args, config, passes, n, info, length, conditions=conditions)
    ident = save_learned_baseline(base, args.out)
    doc = _summary(base, args.out, ident, valid, invalid, t0)
    if args.json:
        print_json(doc)
        return 0
    _print_summary(doc, base)
    print(f"  built in {doc['wall_time_s']:.1f} s")
    return 0
