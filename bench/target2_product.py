"""Target 2 of the field estimator through the product's own command line (issue 21).

Builds learned baselines with ``bridge-monitor baseline build --simulate --method frequency`` (written to files),
then judges sets of passes with ``bridge-monitor assess --simulate --passes N --baseline FILE --json`` and reads the
multi-pass decision the product prints. The world is the target-2 one of ``bench/frequency_statistic.py``:
lateral offset sigma per monitoring vehicle, target-1 sensors, 2e-3 wheel-scale error, +-10 % speed.

    .venv/bin/python bench/target2_product.py [--sigma 0.1] [--references 1] [--train 60] [--sets 10]
        [--size 20] [--out-dir DIR] [--set KEY=VALUE ...]

Each baseline and each set draws its own noise seeds (disjoint: reference r trains on ``8_100_000 + r * 10_000``,
set j of a state on ``SEEDS[state] + j * size``), so no pass is used twice. Prints, per reference, how many sets of
each state the product called ``deviates`` / ``consistent`` / ``undetermined`` and by which test.
"""

from __future__ import annotations

import argparse
import collections
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from frequency_statistic import SEEDS, TARGET1

from bridge_monitor.studies.bound import lateral_overrides

CLI = [sys.executable, "-m", "bridge_monitor.cli"]
REFERENCE_SEEDS = 10_000


def sets_of(over: list[str]) -> list[str]:
    return [a for kv in over for a in ("--set", kv)]


def build(over: list[str], seed: int, passes: int, out: Path) -> dict:
    cmd = [*CLI, "baseline", "build", "--simulate", "--scenario", "intact", "--method", "frequency",
           "--passes", str(passes), "--out", str(out), *sets_of([*over, f"sensors.noise_seed={seed}"])]
    said = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    print("\n".join(f"  {line.strip()}" for line in said.splitlines() if "several passes" in line))
    return json.loads(out.read_text())


def judge_set(over: list[str], scenario: str, seed: int, size: int, baseline: Path) -> dict:
    cmd = [*CLI, "assess", "--simulate", "--scenario", scenario, "--method", "frequency", "--passes", str(size),
           "--baseline", str(baseline), "--json", *sets_of([*over, f"sensors.noise_seed={seed}"])]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode not in (0, 2):  # 2: a pass of the set was invalid; the decision is still printed
        raise SystemExit(f"{' '.join(cmd)}\n{run.stderr}")
    return json.loads(run.stdout)["summary"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sigma", type=float, default=0.1, help="lateral offset [m]")
    ap.add_argument("--references", type=int, default=1)
    ap.add_argument("--train", type=int, default=60, help="healthy passes per baseline")
    ap.add_argument("--sets", type=int, default=10, help="sets per state and reference")
    ap.add_argument("--size", type=int, default=20, help="passes per set")
    ap.add_argument("--out-dir", type=Path, help="keep the baselines here")
    ap.add_argument("--set", action="append", default=[], help="extra scenario override KEY=VALUE (repeatable)")
    args = ap.parse_args()
    over = [*lateral_overrides(args.sigma, TARGET1), *args.set]
    out_dir = args.out_dir or Path(tempfile.mkdtemp(prefix="target2_"))
    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"sigma {args.sigma} m, baselines of {args.train} healthy passes, {args.sets} sets of {args.size} per "
          f"state and reference")
    for r in range(args.references):
        t0 = time.perf_counter()
        path = out_dir / f"reference_{r}.json"
        doc = build(over, SEEDS["train"] + r * REFERENCE_SEEDS, args.train, path)
        freq = doc.get("frequency") or {}  # the stored FrequencyReference
        line = [f"reference {r} ({len(freq.get('frequencies_hz', []))} healthy f1, "
                f"{'with' if freq.get('shares') else 'no'} shares)"]
        for state, scenario in (("intact", "intact"), ("support_fixed", "support_fixed")):
            tally: collections.Counter = collections.Counter()
            tests: collections.Counter = collections.Counter()
            for j in range(args.sets):
                summary = judge_set(over, scenario, SEEDS[state] + (r * args.sets + j) * args.size, args.size, path)
                tally[summary["state"]] += 1
                tests[summary.get("test", "none").split(":")[0]] += 1
            line.append(f"{state}: " + ", ".join(f"{k} {v}" for k, v in sorted(tally.items()))
                        + f" (tests: {dict(tests)})")
        print(" | ".join(line) + f" [{time.perf_counter() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
