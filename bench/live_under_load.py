"""The live (ROS/DDS) tests under CPU load: pass/fail counts over repeated runs.

Starts BUSY busy loops (``yes > /dev/null``, one per core of a 2-core machine by default), then runs the
test modules with the ``ros`` marker RUNS times with ``--dist loadgroup`` as ``make test`` runs them (``-n``
from ``--workers``, 2 by default; ``make test`` uses 3), and prints per test how often it passed and failed,
then the totals. The busy loops are stopped at the end (also on Ctrl-C). Exit status 1 when any test failed in any run.

    .venv/bin/python bench/live_under_load.py                     # 5 runs, 2 busy loops, every live module
    .venv/bin/python bench/live_under_load.py --runs 1 test/ros/test_faults.py
    .venv/bin/python bench/live_under_load.py --busy 0 --workers 0 # no load, serial: the reference

test/hosts (network namespaces, root only, a 30 s link cut) is left out unless named.
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def live_modules() -> list[str]:
    """Test files with at least one test marked ``ros`` (test/hosts excluded)."""
    cmd = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", "ros", "-p", "no:cacheprovider"]
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, check=False)
    files = {line.split("::")[0] for line in out.stdout.splitlines() if "::" in line}
    return sorted(f for f in files if not f.startswith("test/hosts/"))


def outcomes(junit: Path) -> dict[str, tuple[str, float]]:
    """Test id -> (passed | failed | skipped, seconds), from a JUnit XML report."""
    result = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        name = f"{case.get('classname')}::{case.get('name')}"
        kinds = {child.tag for child in case}
        outcome = "failed" if kinds & {"failure", "error"} else "skipped" if "skipped" in kinds else "passed"
        result[name] = (outcome, float(case.get("time") or 0.0))
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", help="test files (default: every file with a ros-marked test)")
    ap.add_argument("--runs", type=int, default=5, help="repetitions (default 5)")
    ap.add_argument("--busy", type=int, default=2, help="busy loops alongside (default 2)")
    ap.add_argument("--workers", type=int, default=2, help="pytest-xdist workers, 0: serial (default 2, as make test)")
    ap.add_argument("--timeout", type=float, default=3600, help="per run [s] (default 3600)")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.busy < 0 or args.workers < 0:
        ap.error("--runs must be >= 1, --busy and --workers >= 0")
    modules = args.modules or live_modules()
    parallel = ["-n", str(args.workers), "--dist", "loadgroup"]
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    seconds: dict[str, list[float]] = collections.defaultdict(list)
    walls, loads = [], [os.getloadavg()[0]]
    busy = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(args.busy)]
    try:
        with tempfile.TemporaryDirectory(prefix="live_under_load-") as tmp:
            for run in range(1, args.runs + 1):
                junit = Path(tmp) / f"run{run}.xml"
                cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "ros", *parallel,
                       f"--junitxml={junit}", *modules]
                t0 = time.monotonic()
                try:
                    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=args.timeout)
                    tail = proc.stdout.strip().splitlines()[-1:] or ["(no output)"]
                except subprocess.TimeoutExpired:
                    tail = [f"timed out after {args.timeout:g} s"]
                walls.append(time.monotonic() - t0)
                loads.append(os.getloadavg()[0])
                got = outcomes(junit) if junit.exists() else {}
                for name, (outcome, took) in got.items():
                    counts[name][outcome] += 1
                    seconds[name].append(took)
                print(f"run {run}/{args.runs}: {walls[-1]:.0f} s, load average {loads[-1]:.1f}, {tail[0]}", flush=True)
                for name, (outcome, _) in sorted(got.items()):
                    if outcome == "failed":
                        print(f"  failed: {name}", flush=True)
    finally:
        for p in busy:
            p.terminate()
        for p in busy:
            p.wait()
    print(f"\n{len(modules)} modules, {args.runs} run(s), {args.busy} busy loop(s), "
          f"{'serial' if not args.workers else f'{args.workers} workers'}; wall per run "
          + ", ".join(f"{w:.0f} s" for w in walls)
          + f"; 1-min load average {', '.join(f'{x:.1f}' for x in loads)} (start, after each run)")
    print(f"{'passed':>6} {'failed':>6} {'skipped':>7} {'max s':>6}  test")
    for name in sorted(counts, key=lambda n: (-counts[n]["failed"], -max(seconds[n]), n)):
        c = counts[name]
        print(f"{c['passed']:>6} {c['failed']:>6} {c['skipped']:>7} {max(seconds[name]):>6.1f}  {name}")
    total = sum(counts.values(), collections.Counter())
    flaky = [n for n, c in counts.items() if c["failed"]]
    print(f"total: {total['passed']} passed, {total['failed']} failed, {total['skipped']} skipped "
          f"({len(counts)} tests x {args.runs} runs); tests that failed at least once: {len(flaky)}")
    return 1 if total["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
