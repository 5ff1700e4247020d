"""``bridge-monitor assess``: Steps 1-4 and the MAC assessment of simulated passes or recorded bags."""

from __future__ import annotations

import sys

from bridge_monitor.cli.common import add_scenario_arguments, print_json, scenario_from_args
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import (
    DEFAULT_THRESHOLD,
    EstimatorConfig,
    load_baseline,
    methods,
    save_baseline,
    summarise,
)


def register(sub) -> None:
    p = sub.add_parser("assess", help="estimate mode shapes (Steps 1-4) and assess the bridge by MAC")
    p.add_argument("bags", nargs="*", metavar="BAG", help="rosbag2 bag(s) with recorded passes")
    p.add_argument("--simulate", action="store_true", help="simulate one pass of the scenario and assess it")
    add_scenario_arguments(p)
    p.add_argument("--baseline", metavar="FILE", help="baseline mode shapes (JSON; default: sines)")
    p.add_argument("--save-baseline", metavar="FILE", help="store the (first valid) assessment as a baseline")
    p.add_argument("--method", choices=methods.names(), default="paper",
                   help="estimation method: " + "; ".join(f"{k}: {v}" for k, v in methods.describe().items()))
    p.add_argument("--pairing", choices=("index", "best"), default="index",
                   help="mode pairing with the baseline: index (the paper) or best (assignment)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                   help=f"mac_mean at or above this is 'consistent' (default {DEFAULT_THRESHOLD})")
    p.add_argument("--json", action="store_true", help="print the assessment(s) as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the estimated mode shapes against the baseline")
    p.set_defaults(func=run)


def _passes(args):
    if args.simulate and args.bags:
        raise BridgeMonitorError("give either --simulate or BAG paths, not both")
    if args.simulate:
        from bridge_monitor.simulation import simulate

        return [simulate(scenario_from_args(args)).pass_data]
    if not args.bags:
        raise BridgeMonitorError("nothing to assess: give --simulate or one or more BAG paths")
    try:
        from bridge_monitor.rosbag_io import read_passes
    except ImportError:
        raise BridgeMonitorError("bag input is not available yet") from None
    passes = []
    for path in args.bags:
        passes.extend(read_passes(path, warn=lambda msg: print(f"bridge-monitor: warning: {msg}", file=sys.stderr)))
    return passes


def _report(a) -> str:
    if not a.valid:
        return f"pass {a.sequence}: INVALID: {a.reason}"
    lines = [
        f"pass {a.sequence}: {a.state} (mac_mean {a.mac_mean:.4f}, threshold {a.threshold:g}, baseline {a.baseline})",
        "  per-mode MAC: " + ", ".join(f"{m:.4f}" for m in a.mac),
        "  fixed points [m]: " + ", ".join(f"{x:g}" for x in a.positions_m),
    ]
    for i, s in enumerate(a.mode_shapes, start=1):
        lines.append(f"  mode {i}: " + ", ".join(f"{v:+.4f}" for v in s))
    lines.append("  singular values: " + ", ".join(f"{v:.3e}" for v in a.singular_values))
    lines.append(f"  condition number of N(t_k): max {a.condition_number['max']:.1f}, "
                 f"median {a.condition_number['median']:.1f}")
    if a.correlation_degree is not None:
        lines.append(f"  correlation degree F (Eq. 41): {a.correlation_degree:.4f}")
    w = a.window
    lines.append(f"  window t_a..t_b: {w['t_a']:.3f}..{w['t_b']:.3f} s ({w['samples']} samples), "
                 f"tau {w['tau_s'] * 1e3:.1f} ms")
    return "\n".join(lines)


def run(args) -> int:
    config = EstimatorConfig(pairing=args.pairing, threshold=args.threshold, method=args.method)
    baseline = load_baseline(args.baseline) if args.baseline else None
    passes = _passes(args)
    est = methods.create(config, baseline)
    results = [est.run(p) for p in passes]
    if args.save_baseline:
        first = next((a for a in results if a.valid), None)
        if first is None:
            raise BridgeMonitorError(f"no valid assessment to save as a baseline: {results[0].reason}")
        save_baseline(first, args.save_baseline)
    if args.plot:
        from bridge_monitor.estimation.plot import plot_mode_shapes

        plot_mode_shapes(results, args.plot, baseline, passes[0].bridge_length if passes else None)
    summary = summarise(results, args.threshold) if len(results) > 1 else None
    if args.json:
        doc = results[0].to_dict() if len(results) == 1 else {
            "assessments": [a.to_dict() for a in results], "summary": summary.to_dict()}
        print_json(doc)
    else:
        for a in results:
            print(_report(a))
        if summary is not None:
            conf = "n/a" if summary.confidence is None else f"{summary.confidence:.3f}"
            mean = "n/a" if summary.mean is None else f"{summary.mean:.4f}"
            print(f"{summary.n} valid passes ({summary.n_invalid} invalid): mean MAC {mean}, "
                  f"state {summary.state} (confidence {conf})")
    invalid = [a for a in results if not a.valid]
    if invalid:
        if args.json:
            return 2
        raise BridgeMonitorError(f"pass {invalid[0].sequence}: {invalid[0].reason}")
    return 0
