"""The states of an ``assess --json --passes N`` run against its learned baseline, and the multi-pass decision
over consecutive sets of passes (what the alarm would say after each set), pooled and by speed.

    .venv/bin/python bench/decision_sets.py BASELINE.json ASSESS.json [--set-size 30]

Prints the single-pass states as assessed, the count below the pooled threshold (the verdict without the
conditions check), the speeds measured, and, when the baseline stores each healthy MAC's speed, the
single-pass states recomputed with the speed-aware threshold (``Baseline.threshold_at``; the MACs do not
depend on it). Per set: the decision with the conditions check and by speed (``decide`` with the
baseline's ``healthy_speeds``, passes outside the conditions left out), the pooled one with the check, and
the one without either (``decide`` on every valid MAC).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from types import SimpleNamespace

from bridge_monitor.estimation.baseline import load_baseline
from bridge_monitor.estimation.decision import decide


def speed_state(base, p: dict) -> str:
    """The single-pass state with the speed-aware threshold, for a pass assessed inside the conditions."""
    if not p["valid"] or p["state"] == "undetermined":
        return p["state"]
    threshold, _, why = base.threshold_at(p["conditions"]["pass"]["speed_mps"])
    return "undetermined" if why else "consistent" if p["mac_mean"] >= threshold else "deviates"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline")
    ap.add_argument("assess_json")
    ap.add_argument("--set-size", type=int, default=30)
    args = ap.parse_args()
    base = load_baseline(args.baseline)
    passes = json.load(open(args.assess_json))["passes"]
    valid = [p for p in passes if p["valid"]]
    below = sum(p["mac_mean"] < base.threshold for p in valid)
    speeds = [p["conditions"]["pass"]["speed_mps"] for p in valid]
    print(f"{len(passes)} passes, {len(valid)} valid; states {dict(Counter(p['state'] for p in passes))}; "
          f"below the pooled threshold {base.threshold:.5f}: {below}/{len(valid)}; measured speed "
          f"{min(speeds):.2f}..{max(speeds):.2f} m/s")
    by_speed = base.healthy_speeds is not None
    if by_speed:
        print(f"  single pass by speed: {dict(Counter(speed_state(base, p) for p in passes))}")
    n = args.set_size
    for k in range(len(passes) // n):
        chunk = passes[k * n:(k + 1) * n]
        items = [SimpleNamespace(valid=p["valid"], mac_mean=p["mac_mean"], state=p["state"], reason=p["reason"],
                                 sequence=p["sequence"], conditions=p.get("conditions")) for p in chunk]
        pooled = decide(items, base.healthy_macs)
        before = decide([p["mac_mean"] for p in chunk if p["valid"]], base.healthy_macs)
        line = f"  set {k} (passes {k * n}..{(k + 1) * n - 1}): "
        if by_speed:
            now = decide(items, base.healthy_macs, healthy_speeds=base.healthy_speeds)
            p = "n/a" if now.p_value is None else f"{now.p_value:.3g}"
            why = f"; {now.reason}" if now.reason else ""
            line += f"by speed {now.state} (p = {p}, against {now.reference_n}{why}); "
        print(line + f"pooled with the check {pooled.state} (n {pooled.n}, outside {pooled.n_outside}); "
              f"without {before.state} (p = {before.p_value:.3g})")


if __name__ == "__main__":
    main()
