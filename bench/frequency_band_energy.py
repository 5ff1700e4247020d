"""Bench: the peak f1 against the energy share above a split, one pass and several (issue 21, targets 1, 2, 4).

Per pass of the target-1 world (``frequency_statistic.TARGET1`` at lateral offset sigma, with ``--set``
overrides on top, e.g. target 4's texture and line laser): the f1 the product reads (the highest peak of the
first modal coordinate history in 2-12 Hz, ``modal_frequency.peak_frequency``) and the share of that history's
spectral energy in 2-12 Hz that lies above ``--split`` Hz (``modal_frequency.band_share``).

Printed, on one set of intact and seized passes:

- one pass: the AUC of |f1 - median intact f1|, of f1 itself and of the share (intact against seized), and the
  seized passes whose peak lies below the split;
- with ``--references K``: K disjoint healthy references of ``--train`` passes each (seed offsets of 10 000).
  Per reference: the product's single-pass rule (above the L-th largest healthy value) on f1 and on the share.
  Per reference and number of passes n in ``--multipass``: of ``--trials`` sets of n passes drawn from the
  fresh intact and from the seized passes, how many are called ``deviates`` by the product's decision on f1
  (``decision.decide_frequency``, alpha ``FREQUENCY_ALPHA``) and by the one-sided rank test on the share at the
  same alpha (``decision.decide`` on the negated shares: a raised share is worse).

    BRIDGE_MONITOR_KERNEL=auto .venv/bin/python bench/frequency_band_energy.py [--sigma 0.02] [--passes 30]
        [--split 4.5] [--references 0 --train 60 --multipass 10,15,20 --trials 100] [--dump F] [--load F]
        [--set k=v ...] [--method robust|field]

``--dump F`` writes every pass's f1 and share (and seed, speed) to F; ``--load F`` evaluates such a file again
without simulating.
"""

from __future__ import annotations

import argparse
import json
import zlib
from pathlib import Path

import numpy as np
from frequency_statistic import passes

from bridge_monitor.estimation import modal_frequency
from bridge_monitor.estimation.decision import FREQUENCY_ALPHA, decide, decide_frequency
from bridge_monitor.studies.detection import auc

OFFSET = 10_000  # seeds between disjoint references


def measured(sigma: float, role: str, count: int, extra, split: float, offset: int = 0,
             method: str = "robust") -> list[dict]:
    """f1 [Hz] and energy share above ``split`` of each valid pass of one role, from ``method``'s Step-2 D
    (``robust``: the frequency method's default stages; ``field``: its ``frequency.stages field``)."""
    rows, _ = passes(sigma, role, count, extra, method=method, offset=offset)
    out = []
    for _, d, t, cond in rows:
        dt = float(np.median(np.diff(t)))
        h = modal_frequency.modal_histories(d, 1)[0]
        out.append({"f1": modal_frequency.peak_frequency(h, dt),
                    "share": modal_frequency.band_share(h, dt, split), "speed": getattr(cond, "speed", None)})
    return out


def single_pass(got: dict, split: float) -> None:
    f1 = {s: np.array([r["f1"] for r in rows]) for s, rows in got.items()}
    share = {s: np.array([r["share"] for r in rows]) for s, rows in got.items()}
    centre = float(np.median(f1["intact"]))
    dev = {s: np.abs(v - centre) for s, v in f1.items()}
    low = share["support_fixed"][f1["support_fixed"] < split]
    print(f"  one pass, {f1['intact'].size} intact + {f1['support_fixed'].size} seized: |f1 - {centre:.2f} Hz| AUC "
          f"{auc(-dev['intact'], -dev['support_fixed']):.3f}; f1 AUC {auc(-f1['intact'], -f1['support_fixed']):.3f}; "
          f"energy share above {split:g} Hz AUC {auc(-share['intact'], -share['support_fixed']):.3f} (median intact "
          f"{np.median(share['intact']):.2f}, seized {np.median(share['support_fixed']):.2f})")
    print(f"  seized passes with f1 below {split:g} Hz: {low.size} of {f1['support_fixed'].size}; their energy "
          f"share above it {np.round(np.sort(low), 2).tolist()}")


def single_rule(got: dict, references: dict, alpha: float = 0.05) -> None:
    """Per reference: the product's single-pass rule (``modal_frequency.judge``) on f1 and, with the healthy
    shares in its place, on the share: the fresh seized passes detected and the fresh intact ones flagged."""
    for name, ref in references.items():
        cells = []
        for key in ("f1", "share"):
            h = np.array([r[key] for r in ref])
            judged = modal_frequency.FrequencyReference(
                center_hz=float(np.median(h)), deviations_hz=np.abs(h - np.median(h)), threshold_hz=0.0,
                false_alarm=alpha, frequencies_hz=h)
            verdicts = {s: [modal_frequency.judge([r[key]], judged) for r in rows] for s, rows in got.items()}
            lo = verdicts["intact"][0]["extremes"]
            if not lo:
                cells.append(f"{key}: too few healthy passes")
                continue
            above = {s: np.mean([v["deviates"] for v in vs]) for s, vs in verdicts.items()}
            cells.append(f"{key}: detected {above['support_fixed']:.2f}, intact flagged {above['intact']:.2f}")
        print(f"  reference {name} ({len(ref)} healthy, L = {lo}) | " + " | ".join(cells))


def multipass(got: dict, references: dict, sizes: list[int], trials: int) -> None:
    """Per reference and set size: sets called ``deviates`` by the f1 decision and by the share's rank test."""
    fresh = {s: (np.array([r["f1"] for r in rows]), np.array([r["share"] for r in rows])) for s, rows in got.items()}
    for name, ref in references.items():
        hf1 = np.array([r["f1"] for r in ref])
        hshare = np.array([r["share"] for r in ref])
        line = [f"reference {name} ({hf1.size} healthy)"]
        for n in sizes:
            rng = np.random.default_rng([n, zlib.crc32(name.encode())])
            cells = []
            for s, (f1, share) in fresh.items():
                sets = [rng.choice(f1.size, n, replace=False) for _ in range(trials)]
                by_f1 = sum(decide_frequency(f1[g], hf1).state == "deviates" for g in sets)
                by_share = sum(decide(-share[g], -hshare, FREQUENCY_ALPHA).state == "deviates" for g in sets)
                cells.append(f"{s} {by_f1}/{by_share}")
            line.append(f"n={n}: " + ", ".join(cells))
        print("  " + " | ".join(line))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigma", type=float, default=0.02)
    ap.add_argument("--passes", type=int, default=30, help="fresh passes per state")
    ap.add_argument("--split", type=float, default=4.5, help="Hz")
    ap.add_argument("--references", type=int, default=0, help="disjoint healthy references for --multipass")
    ap.add_argument("--train", type=int, default=60, help="passes per reference")
    ap.add_argument("--multipass", default="10,15,20", help="set sizes")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--dump", type=Path)
    ap.add_argument("--load", type=Path)
    ap.add_argument("--set", action="append", default=[], help="extra scenario override k=v")
    ap.add_argument("--method", default="robust", choices=("robust", "field"),
                    help="the stages whose D is read: robust (frequency's default) or field (frequency.stages field)")
    args = ap.parse_args()
    if args.load:
        doc = json.loads(args.load.read_text())
        got, refs, args.split = doc["fresh"], doc["references"], doc["split"]
        args.sigma, args.set, args.method = doc["sigma"], doc["set"], doc.get("method", "robust")
    else:
        got = {s: measured(args.sigma, s, args.passes, args.set, args.split, method=args.method)
               for s in ("intact", "support_fixed")}
        refs = {str(k): measured(args.sigma, "train", args.train, args.set, args.split, offset=k * OFFSET,
                                 method=args.method) for k in range(args.references)}
        if args.dump:
            args.dump.write_text(json.dumps({"sigma": args.sigma, "set": args.set, "split": args.split,
                                             "method": args.method, "fresh": got, "references": refs}))
    print(f"sigma {args.sigma:g} m, overrides {args.set or 'none'}, split {args.split:g} Hz, {args.method} stages")
    single_pass(got, args.split)
    if refs:
        print("  one pass by the single-pass rule at 5 % (modal_frequency.judge's L), per reference:")
        single_rule(got, refs)
        print(f"  sets called deviates of {args.trials} (f1 decision / share rank test, alpha {FREQUENCY_ALPHA:g}):")
        multipass(got, refs, [int(v) for v in args.multipass.split(",")], args.trials)


if __name__ == "__main__":
    main()
