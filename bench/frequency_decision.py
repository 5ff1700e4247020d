"""Bench: the multi-pass frequency decision on several disjoint healthy references (issue 21, target 2).

Target-2 world: the field study's lateral-offset setting at sigma (paper convoy, isotropic road, trucks on)
plus target 1's datasheet sensors, wheel-scale error 2e-3 and speed +-10 % between passes, estimated by the
``frequency`` method (``field_case`` rows, as ``bound.multipass``). Reference r uses the seeds of
``bound.SEEDS`` plus r * 1000 for its training (healthy baseline), intact and seized passes, so the references
and their test pools are disjoint sets of passes; reference 0 is ``bound.multipass``'s own.

    # simulate once (cached per 10 passes in CACHE), write every pass's f1, speed and MAC to DUMP
    .venv/bin/python bench/frequency_decision.py simulate DUMP [--references 0,1,2,3] [--counts 40,60,60]
        [--sigma 0.1] [--jobs 2] [--cache-dir CACHE] [--set k=v ...]
    # per reference (each dump's training passes, or --size of them), trials of 20 passes drawn from the
    # fresh intact and seized passes of every dump: how often each rule says `deviates`
    .venv/bin/python bench/frequency_decision.py evaluate DUMP [DUMP ...] [--trials 100] [--passes 20] [--size N]
    # the single-pass statistic |f1 - centre| per reference: AUC, detection, the missed seized passes' f1
    .venv/bin/python bench/frequency_decision.py single DUMP [DUMP ...]
    # the false alarms' spread over many references drawn from all healthy passes (why references differ)
    .venv/bin/python bench/frequency_decision.py conditional DUMP [DUMP ...] [--size 40] [--count 100]
    # the single-pass rules per reference against the pooled fresh intact and seized passes of every dump:
    # the rule before (|f1 - centre|), the conformal level alone, a two-sided range, the product's (judge)
    .venv/bin/python bench/frequency_decision.py threshold DUMP [DUMP ...] [--size N] [--join 0,1,2]
"""

from __future__ import annotations

import argparse
import json
import zlib
from pathlib import Path

import numpy as np

from bridge_monitor.estimation import modal_frequency as mf
from bridge_monitor.estimation.baseline import learn_frequency_reference
from bridge_monitor.estimation.decision import decide, decide_frequency
from bridge_monitor.studies.bound import simulated_cases
from bridge_monitor.studies.detection import grade_overrides

#: Target 1's sensors, wheels and speed spread, on top of the lateral offset (as the frequency bench).
TARGET1 = (*grade_overrides("realistic"), "sensors.odometry.wheel_circumference_error=2e-3",
           "passes.speed_spread=0.1")
OFFSET = 1000  # seeds between references
TAIL_HZ = 5.0  # the healthy f1's truck-coupled upper tail starts about here


def simulate(dump: Path, references, counts, sigma: float, jobs: int, cache_dir: Path | None, extra=()) -> None:
    """Simulate and assess every reference's passes (``extra``: overrides on top of the target-2 world); write
    {reference: {role: [pass]}} to ``dump``."""
    from bridge_monitor.studies.runner import run_cases

    cases = [c for r in references for c in simulated_cases([sigma], counts, ["frequency"], [*TARGET1, *extra],
                                                              seed_offset=r * OFFSET)]
    rows, stats = run_cases(cases, jobs=jobs, cache_dir=cache_dir, desc="frequency decision")
    out: dict = {"sigma": sigma, "counts": list(counts), "references": {}}
    for r in references:
        lo = r * OFFSET
        mine = [row for row in rows if lo <= int(row["case"].rsplit("=", 1)[1]) < lo + OFFSET]
        out["references"][str(r)] = {
            role: [{"seed": row["seed"], "valid": bool(row.get("valid")),
                    "f1": (row.get("frequencies_hz") or [None])[0], "speed": row.get("speed"),
                    "temperature": row.get("temperature"), "mac": row.get("mac_mean")}
                   for row in mine if row["role"] == role]
            for role in ("train", "intact", "support_fixed")}
    dump.write_text(json.dumps(out, indent=1))
    print(f"{stats.total} cases, {stats.cached} cached, {stats.computed} computed, {stats.failed} failed, "
          f"{stats.seconds:.0f} s -> {dump}")


def f1_values(rows: list[dict]) -> np.ndarray:
    """The f1 [Hz] of the valid passes that have one."""
    f = np.array([r["f1"] for r in rows if r["valid"] and r["f1"] is not None], dtype=float)
    return f[np.isfinite(f)]


def before(new: np.ndarray, healthy: np.ndarray):
    """The rule before: ``decide`` on -|f1 - centre| against the held-out -deviations at alpha 0.05
    (``learn_frequency_reference``: centre the median of the even half, deviations of the odd half)."""
    ref = learn_frequency_reference(healthy, 0.05)
    return decide(-np.abs(new - ref.center_hz), -ref.deviations_hz)


RULES = {"before (|f1 - centre|, alpha 0.05)": before,
         "now (decide_frequency, alpha 5e-4)": decide_frequency,
         "now's test at alpha 0.05": lambda new, healthy: decide_frequency(new, healthy, alpha=0.05)}


def references(docs: list[dict], size: int | None) -> dict[str, np.ndarray]:
    """Each dump's training passes as references (split into disjoint references of ``size`` passes)."""
    out = {}
    for doc in docs:
        for r, roles in doc["references"].items():
            f = f1_values(roles["train"])
            if not f.size:
                continue
            step = min(size or f.size, f.size)
            for k in range(0, f.size - step + 1, step):
                out[f"{r}" + (f"[{k}:{k + step}]" if step < f.size else "")] = f[k:k + step]
    return out


def pools(docs: list[dict]) -> dict[str, np.ndarray]:
    """Every fresh intact and seized pass of the dumps (the test pools)."""
    return {s: np.concatenate([f1_values(roles[s]) for doc in docs for roles in doc["references"].values()])
            for s in ("intact", "support_fixed")}


def evaluate(dumps, trials: int, passes: int, size: int | None, seed: int = 0) -> None:
    """Per reference: how many of ``trials`` intact and seized trials of ``passes`` passes, drawn without
    replacement from the pools of every dump, each rule calls ``deviates``."""
    docs = [json.loads(Path(d).read_text()) for d in dumps]
    pool = pools(docs)
    print(f"pools: {pool['intact'].size} intact, {pool['support_fixed'].size} seized passes; "
          f"{trials} trials of {passes} per state and reference")
    print(f"pools' share above {TAIL_HZ:g} Hz: intact {np.mean(pool['intact'] > TAIL_HZ):.2f}, seized "
          f"{np.mean(pool['support_fixed'] > TAIL_HZ):.2f}")
    for name, healthy in references(docs, size).items():
        rng = np.random.default_rng([seed, zlib.crc32(name.encode())])  # trials independent of other references
        drawn = {s: [rng.choice(v.size, passes, replace=False) for _ in range(trials)] for s, v in pool.items()}
        line = []
        for rule, judge in RULES.items():
            hits = {s: sum(judge(pool[s][g], healthy).state == "deviates" for g in drawn[s]) for s in pool}
            line.append(f"{rule}: intact {hits['intact']:3d}, seized {hits['support_fixed']:3d}")
        centre = learn_frequency_reference(healthy, 0.05).center_hz
        head = (f"reference {name:10s} ({healthy.size} healthy, median {np.median(healthy):.2f} Hz, the rule before's "
                f"centre {centre:.2f} Hz, above {TAIL_HZ:g} Hz {np.sum(healthy > TAIL_HZ)})")
        print(" | ".join([head, *line]))


def conditional(dumps, size: int, count: int, trials: int, passes: int, seed: int = 1) -> None:
    """Why one reference differs from another: ``count`` references of ``size`` passes drawn from every
    healthy pass of the dumps, each judging ``trials`` intact trials drawn from the remaining healthy passes
    and ``trials`` seized ones; per rule, the spread of the false alarms over the references."""
    docs = [json.loads(Path(d).read_text()) for d in dumps]
    healthy = np.concatenate([f1_values(roles[s]) for doc in docs for roles in doc["references"].values()
                              for s in ("train", "intact")])
    seized = pools(docs)["support_fixed"]
    rng = np.random.default_rng(seed)
    got: dict[str, list] = {rule: [] for rule in RULES}
    for _ in range(count):
        perm = rng.permutation(healthy.size)
        ref, rest = healthy[perm[:size]], healthy[perm[size:]]
        sets = {"intact": [rest[rng.choice(rest.size, passes, replace=False)] for _ in range(trials)],
                "support_fixed": [seized[rng.choice(seized.size, passes, replace=False)] for _ in range(trials)]}
        for rule, judge in RULES.items():
            got[rule].append([sum(judge(x, ref).state == "deviates" for x in sets[s]) for s in sets])
    print(f"{healthy.size} healthy and {seized.size} seized passes; {count} references of {size} drawn from the "
          f"healthy ones, each judging {trials} intact trials (from the other healthy passes) and {trials} seized "
          f"trials of {passes}")
    for rule, v in got.items():
        a = np.array(v)
        print(f"  {rule}: false alarms per reference mean {a[:, 0].mean():.2f}/{trials}, median "
              f"{np.median(a[:, 0]):.0f}, max {a[:, 0].max()}, references with any {np.mean(a[:, 0] > 0):.2f}; "
              f"detections mean {a[:, 1].mean():.1f}/{trials}, 10th percentile {np.percentile(a[:, 1], 10):.0f}, "
              f"min {a[:, 1].min()}")


def single(dumps) -> None:
    """Per dump and reference: the single-pass statistic |f1 - centre| (``learn_frequency_reference`` on the
    training passes) on the fresh passes: AUC, detection at the learned 5 % threshold, and where the missed
    seized passes read their f1."""
    from bridge_monitor.studies.detection import auc

    for dump in dumps:
        for r, roles in json.loads(Path(dump).read_text())["references"].items():
            train, intact, seized = (f1_values(roles[s]) for s in ("train", "intact", "support_fixed"))
            ref = learn_frequency_reference(train, 0.05)
            dev = {s: np.abs(v - ref.center_hz) for s, v in (("intact", intact), ("seized", seized))}
            missed = seized[dev["seized"] <= ref.threshold_hz]
            low, hit = np.mean(seized < TAIL_HZ), np.mean(dev["seized"] > ref.threshold_hz)
            print(f"{dump} reference {r}: {train.size} + {intact.size} + {seized.size} passes; AUC "
                  f"{auc(-dev['intact'], -dev['seized']):.3f}, detected {hit:.2f} "
                  f"and fresh intact flagged {np.mean(dev['intact'] > ref.threshold_hz):.2f} at the threshold "
                  f"{ref.threshold_hz:.2f} Hz about {ref.center_hz:.2f} Hz; seized f1 below {TAIL_HZ:g} Hz {low:.2f}; "
                  f"missed seized f1 {np.round(np.sort(missed), 2).tolist()}")


def threshold(dumps, size: int | None, joins: list[str], alpha: float = 0.05) -> None:
    """Per reference (each dump's training passes, split by ``size``; ``joins``: names of references to
    concatenate into one), the single-pass false alarm on every fresh intact pass of the dumps and the
    detection of every seized one, for four rules: the rule before (|f1 - centre| against the k-th largest
    held-out deviation, ``learn_frequency_reference``); above the L-th largest healthy f1 at the conformal
    level L = floor(alpha (N + 1)) (false alarm <= alpha on average over references); the two-sided range
    with the extremes that keep alpha on one reference with 95 % confidence; and the product's
    (``modal_frequency.judge``: above the L-th largest, L keeping alpha on one reference with 95 % confidence)."""
    from scipy import stats

    docs = [json.loads(Path(d).read_text()) for d in dumps]
    pool = pools(docs)
    everyone = np.sort(np.concatenate([pool["intact"], *(f1_values(roles["train"]) for doc in docs
                                                         for roles in doc["references"].values())]))
    refs = references(docs, size)
    for group in joins:
        names = group.split(",")
        refs["+".join(names)] = np.concatenate([refs.pop(n) for n in names])
    print(f"fresh pools: {pool['intact'].size} intact, {pool['support_fixed'].size} seized passes; all healthy "
          f"{everyone.size}; requested false alarm {alpha:g}")

    def line(name: str, lo: float, hi: float) -> str:  # false alarm and detection outside [lo, hi]
        fa, hit = (np.mean((pool[p] < lo) | (pool[p] > hi)) for p in ("intact", "support_fixed"))
        return (f"{name}: {lo:.2f}..{hi:.2f} Hz, all healthy outside {np.mean(everyone < lo):.3f} below, "
                f"{np.mean(everyone > hi):.3f} above: FA {fa:.3f}, detected {hit:.3f}")

    for name, h in refs.items():
        n, s = h.size, np.sort(h)
        lines = [f"reference {name} ({n} healthy, {np.sum(h > TAIL_HZ)} above {TAIL_HZ:g} Hz)"]
        old = learn_frequency_reference(h, alpha)
        if old is not None:
            lines.append(line(f"before (centre {old.center_hz:.2f} Hz)", old.center_hz - old.threshold_hz,
                              old.center_hz + old.threshold_hz))
        if k := int(np.floor(alpha * (n + 1) + 1e-12)):
            lines.append(line(f"conformal, above the largest but {k - 1}", -np.inf, s[n - k]))
        m = 0  # the two-sided budget: 2m extremes with P(Bin(n, alpha) <= 2m - 1) <= 0.05
        while 2 * (m + 1) <= n and stats.binom.cdf(2 * m + 1, n, alpha) <= 0.05:
            m += 1
        lines.append(line(f"two-sided, {m} a side", s[m - 1], s[n - m]) if m else "two-sided: none")
        ref = mf.FrequencyReference(0.0, np.zeros(0), 0.0, alpha, h)
        if lo := mf.single_pass_extremes(n, alpha):
            got = [np.mean([mf.judge([f], ref)["deviates"] for f in pool[p]]) for p in ("intact", "support_fixed")]
            lines.append(f"now (judge), above the largest but {lo - 1}, {s[n - lo]:.2f} Hz: FA {got[0]:.3f}, "
                         f"detected {got[1]:.3f}")
        else:
            lines.append(f"now (judge): undetermined (fewer than {mf.minimum_single_pass_healthy(alpha)} healthy)")
        print("\n    ".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate")
    s.add_argument("dump", type=Path)
    s.add_argument("--references", default="0,1,2,3")
    s.add_argument("--counts", default="40,60,60", help="train,intact,support_fixed per reference")
    s.add_argument("--sigma", type=float, default=0.1)
    s.add_argument("--jobs", type=int, default=2)
    s.add_argument("--cache-dir", type=Path, default=None)
    s.add_argument("--set", action="append", default=[], help="extra scenario override k=v")
    sub.add_parser("single").add_argument("dumps", nargs="+", type=Path)
    t = sub.add_parser("threshold")
    t.add_argument("dumps", nargs="+", type=Path)
    t.add_argument("--size", type=int, default=None, help="split each dump's training passes into references")
    t.add_argument("--join", action="append", default=[], help="references to concatenate, e.g. 0,1,2")
    for name in ("evaluate", "conditional"):
        e = sub.add_parser(name)
        e.add_argument("dumps", nargs="+", type=Path)
        e.add_argument("--trials", type=int, default=100)
        e.add_argument("--passes", type=int, default=20)
        e.add_argument("--size", type=int, default=None if name == "evaluate" else 40,
                       help="passes per reference (evaluate: split each dump's training passes; default whole)")
        if name == "conditional":
            e.add_argument("--count", type=int, default=100, help="references drawn")
    args = ap.parse_args()
    if args.command == "simulate":
        simulate(args.dump, [int(r) for r in args.references.split(",")],
                 tuple(int(c) for c in args.counts.split(",")), args.sigma, args.jobs, args.cache_dir, args.set)
    elif args.command == "single":
        single(args.dumps)
    elif args.command == "threshold":
        threshold(args.dumps, args.size, args.join)
    elif args.command == "evaluate":
        evaluate(args.dumps, args.trials, args.passes, args.size)
    else:
        conditional(args.dumps, args.size, args.count, args.trials, args.passes)


if __name__ == "__main__":
    main()
