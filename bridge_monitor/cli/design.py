"""``bridge-monitor design``: rank candidate convoys by predicted detection of a seized support."""

from __future__ import annotations

from pathlib import Path

from bridge_monitor.cli.common import add_scenario_arguments, print_json
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import methods


def _floats(text: str, what: str, integer: bool = False) -> tuple:
    try:
        values = tuple(int(v) if integer else float(v) for v in text.split(","))
    except ValueError:
        raise BridgeMonitorError(f"--{what}: expected a comma-separated list of numbers, got {text!r}") from None
    if not values or any(v <= 0 for v in values):
        raise BridgeMonitorError(f"--{what}: every value must be > 0, got {text!r}")
    return values


def register(sub) -> None:
    p = sub.add_parser("design", help="rank candidate convoys by predicted detection of a seized support")
    add_scenario_arguments(p)
    p.add_argument("--method", choices=methods.names(), default="robust",
                   help="estimation method (default robust: the paper method detects nothing with real sensors)")
    p.add_argument("--vehicles", metavar="N,N", help="vehicle counts to try (default 4,5,6; --quick 4)")
    p.add_argument("--spacings", metavar="M,M", help="spacings [m] to try (default 1,2,3,5; --quick 1,2,3)")
    p.add_argument("--speeds", metavar="V,V", help="speeds [m/s] to try (default 5,10,15; --quick 10)")
    p.add_argument("--quick", action="store_true", help="fewer candidates and passes")
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)")
    p.add_argument("--cache", default="study-results/cache", metavar="DIR", help="case cache (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print the ranked candidates as JSON")
    p.add_argument("--tolerances", action="store_true",
                   help="print the convoy tolerances from the Step-2 residual bound instead (lateral track-keeping "
                        "sigma for single-pass detection, passes per convoy, line-laser width; docs/field.md)")
    p.set_defaults(func=run)


def run(args) -> int:
    from bridge_monitor.studies.design import FALSE_ALARM, design
    from bridge_monitor.workers import default_jobs

    bounds = {}
    for key, opt, integer in (("vehicles", "vehicles", True), ("spacing", "spacings", False),
                              ("speed", "speeds", False)):
        text = getattr(args, opt)
        if text is not None:
            bounds[key] = _floats(text, opt, integer)
    if args.tolerances:
        return _tolerances(args)
    jobs = args.jobs if args.jobs is not None else default_jobs()
    if jobs < 1:
        raise BridgeMonitorError(f"--jobs must be a positive integer, got {jobs}")
    ranked = design(args.scenario, args.overrides, args.method, quick=args.quick, bounds=bounds, jobs=jobs,
                    cache_dir=Path(args.cache))
    if args.json:
        print_json({"scenario": args.scenario, "method": args.method, "false_alarm": FALSE_ALARM,
                    "candidates": [c.to_dict() for c in ranked]})
        return 0
    print(f"scenario {args.scenario}, method {args.method}: a seized left support detected per pass at "
          f"{FALSE_ALARM:.0%} false alarm, best first. detect: at the ROC's {FALSE_ALARM:.0%} point; learned / FA: "
          "with the threshold learned from this run's intact passes, and its false alarm on fresh ones")
    print(f"{'vehicles':>8} {'spacing':>8} {'speed':>6} {'kappa max':>10} {'AUC':>6} {'detect':>7} {'learned':>8} "
          f"{'FA':>5} {'passes':>7}")
    for c in ranked:
        d = c.to_dict()
        head = f"{d['vehicles']:>8} {d['spacing_m']:>7g}m {d['speed_m_s']:>5g} "
        if not d["usable"]:
            print(head + f"  too few valid passes ({d['invalid_passes']} refused)")
            continue
        print(head + f"{d['condition_number_max']:>10.0f} {d['auc']:>6.3f} {d['detection']:>7.2f} "
              f"{d['detection_learned_threshold']:>8.2f} {d['false_alarm_learned_threshold']:>5.2f} "
              f"{d['passes_needed']!s:>7}")
    return 0


def _mm(sigma: float) -> str:
    return f"{sigma * 1e3:.3g} mm"


def _passes(n) -> str:
    return "> 100000" if n is None else str(n)


def _tolerances(args) -> int:
    from bridge_monitor.studies.design import FALSE_ALARM, tolerances

    t = tolerances(args.scenario, args.overrides, args.method)
    if args.json:
        print_json({"scenario": args.scenario, "method": args.method, "false_alarm": FALSE_ALARM, **t})
        return 0
    print(f"scenario {args.scenario}, method {args.method}, coherence {t['coherence']}: convoy tolerances for a "
          f"seized left support, detection >= 0.8 at {FALSE_ALARM:.0%} false alarm (Step-2 residual bound; "
          f"d' from q = residual / signal of mode {t['law']['mode'] + 1}, interpolated through simulated "
          f"(q, d') = {', '.join(f'({q:.3g}, {d:.3g})' for q, d in zip(t['law']['q'], t['law']['d'], strict=True))} "
          "of the paper's convoy; another bridge or convoy extrapolates)")
    sigmas = list(t["bands"][0]["residual_rms_m"])
    print(f"{'mode':>4} {'band [1/m]':>13} {'signal':>9} " + " ".join(f"{'res ' + s + ' m':>13}" for s in sigmas))
    for b in t["bands"]:
        lo, hi = b["band_cycle_m"]
        print(f"{b['mode']:>4} {lo:>6.3g}-{hi:<6.3g} {b['signal_rms_m'] * 1e6:>7.1f}um "
              + " ".join(f"{b['residual_rms_m'][s] * 1e6:>11.1f}um" for s in sigmas))
    print(f"lateral track-keeping tolerance (single pass): sigma <= {_mm(t['tolerance_m'])} per vehicle")
    print("passes needed, independent offsets per pass (evidence: d' sqrt(N); mean residual: rms / sqrt(N)):")
    for p in t["passes"]:
        print(f"  {p['convoy']:<14} sigma {_mm(p['sigma_m']):>7}: single-pass AUC {p['auc']:.2f}, evidence "
              f"{_passes(p['passes']):>6} passes, mean residual {_passes(p['passes_mean_residual']):>6}")
    print("line-laser width (same bridge and convoy):")
    for w in t["line_width"]:
        print(f"  width {w['line_width_m'] * 1e3:>4.0f} mm: tolerance {_mm(w['tolerance_m']):>7}, "
              f"passes at sigma 100 mm {_passes(w['passes_at_0.1m']):>7}")
    print("tire footprint: no change (Step 2 subtracts what the lasers read; the footprint filters only what the "
          "tire feels, the same for both vehicles on one track)")
    return 0
