"""``make bench``: run the benchmarks behind docs/measured_figures.md and write their output into it.

    .venv/bin/python bench/run_all.py [--full] [--only NAME,NAME] [--no-write]

Quick settings by default (a few minutes on 2 cores); ``--full`` (``make bench BENCH_FULL=1``) the settings
of the hand-measured figures, including the live DDS benchmarks. Each benchmark prints its own comparison
in the same run (the compiled simulation kernel against the plain numpy per-step reference, the position
fit's options against its defaults, ...); this script runs them one after the other, each as its own
process with a timeout, and replaces the section of docs/measured_figures.md between the markers below with
one entry per benchmark: its command, wall time, exit status and the last lines it printed (``--only``
replaces those entries and keeps the others). The load
average is recorded with them: on a shared machine compare ratios within one run, not across runs.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "measured_figures.md"
BEGIN = "<!-- bench: begin (make bench writes this section: bench/run_all.py) -->"
END = "<!-- bench: end -->"
PY = sys.executable
BM = str(Path(PY).with_name("bridge-monitor"))
BASELINE_OUT = str(ROOT / "build" / "bench" / "baseline.json")

#: name -> (what it measures, quick command, full command, timeout [s], last lines kept)
BENCHES: dict[str, tuple[str, list[str], list[str], float, int]] = {
    "simulation": ("one simulated pass: compiled kernel against the numpy per-step reference",
                   [PY, "bench/bench_simulation.py", "--repeat", "5", "--passes", "20"],
                   [PY, "bench/bench_simulation.py", "--repeat", "30", "--passes", "200", "--processes", "5"],
                   900, 14),
    "kernel_agreement": ("compiled kernel against the numpy reference, every array of simulate()",
                         [PY, "bench/kernel_agreement.py"], [PY, "bench/kernel_agreement.py", "--estimates"], 900, 4),
    "estimation": ("Steps 1-4 on one pass and many noisy realisations",
                   [PY, "bench/bench_estimation.py", "--realisations", "100"], [PY, "bench/bench_estimation.py"],
                   900, 6),
    "latency": ("MAC latency after the crossing without DDS: sync core wait + estimate CPU",
                [PY, "bench/bench_latency.py", "--repeat", "3"], [PY, "bench/bench_latency.py", "--repeat", "7"],
                600, 6),
    "position_fit": ("position_tail_s 0 and position_solver active_set / warm against the defaults (MACs, CPU)",
                     [PY, "bench/position_fit_options.py", "--quick"], [PY, "bench/position_fit_options.py"],
                     900, 4),
    "target1_pass": ("CPU per target-1 pass (robust, field, frequency with the field stages), full and warm solver",
                     [PY, "bench/target1_pass_cost.py", "--passes", "2", "--rounds", "2"],
                     [PY, "bench/target1_pass_cost.py"], 900, 10),
    "replay_ceiling": ("per-message CPU of bag_replay and the sync node (rclpy and the sync core)",
                       [PY, "bench/replay_ceiling.py", "--messages", "30000"],
                       [PY, "bench/replay_ceiling.py", "--messages", "120000"], 300, 3),
    "baseline_build": ("learned baseline from simulated passes (realistic, robust), 2 worker processes",
                       [BM, "baseline", "build", "--simulate", "--scenario", "realistic", "--passes", "40",
                        "--method", "robust", "--jobs", "2", "--out", BASELINE_OUT],
                       [BM, "baseline", "build", "--simulate", "--scenario", "realistic", "--passes", "200",
                        "--method", "robust", "--jobs", "2", "--out", BASELINE_OUT], 1800, 3),
    "cli": ("whole-process start-up of the command line",
            [PY, "bench/bench_cli.py", "--runs", "3"], [PY, "bench/bench_cli.py", "--runs", "10"], 600, 8),
    "ros": ("the node graph over DDS: losses and MAC latency (live; full only)",
            [], [PY, "bench/bench_ros.py", "--executors", "events"], 1800, 10),
    "bags": ("bag_replay into the sync node at rising rates, offline assessment (live; full only)",
             [], [PY, "bench/bench_bags.py", "--rates", "1", "4", "8", "16"], 1800, 10),
}


def run_one(name: str, full: bool) -> str:
    what, quick_cmd, full_cmd, timeout, keep = BENCHES[name]
    cmd = full_cmd if full else quick_cmd
    shown = " ".join(os.path.relpath(c, ROOT) if c.startswith(str(ROOT)) else c for c in cmd)
    if not cmd:
        return ""
    print(f"== {name}: {shown}", flush=True)
    (ROOT / "build" / "bench").mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
        out, status = p.stdout + (p.stderr if p.returncode else ""), f"exit {p.returncode}"
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        status = f"timed out after {timeout:.0f} s"
    wall = time.perf_counter() - t
    lines = [ln for ln in out.splitlines() if ln.strip() and "\r" not in ln][-keep:]
    print("\n".join(lines), flush=True)
    body = "\n".join(lines) or "(no output)"
    stamp = f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, load average {os.getloadavg()[0]:.1f}"
    return (f"{ENTRY}{name} -->\n**{name}** ({stamp}): {what}. `{shown}`: {wall:.0f} s, {status}\n\n"
            f"```\n{body}\n```\n")


ENTRY = "<!-- bench entry: "


def write(head: str, entries: dict[str, str]) -> None:
    """Replace the generated section's header and the given entries; entries of other benchmarks stay."""
    text = DOC.read_text()
    if BEGIN in text and END in text:
        before, rest = text.split(BEGIN, 1)
        section, after = rest.split(END, 1)
    else:
        before, section, after = text.rstrip("\n") + "\n\n## Generated by make bench\n\n", "", "\n"
    old = {}
    for part in section.split(ENTRY)[1:]:
        old[part.split(" -->", 1)[0]] = ENTRY + part.rstrip("\n") + "\n"
    merged = old | entries
    body = "\n".join(merged[n] for n in BENCHES if n in merged)
    DOC.write_text(f"{before}{BEGIN}\n{head}{body}{END}{after}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the full settings (also BENCH_FULL=1 in the environment)")
    ap.add_argument("--only", default="", help="comma-separated benchmark names: " + ", ".join(BENCHES))
    ap.add_argument("--no-write", action="store_true", help="print only; leave docs/measured_figures.md alone")
    args = ap.parse_args()
    full = args.full or os.environ.get("BENCH_FULL", "") not in ("", "0")
    names = [n for n in args.only.split(",") if n] or list(BENCHES)
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        print(f"run_all.py: error: unknown benchmark {unknown[0]!r} (known: {', '.join(BENCHES)})", file=sys.stderr)
        return 2
    load = os.getloadavg()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    t0 = time.perf_counter()
    entries = {n: e for n in names if (e := run_one(n, full))}
    head = (f"Last run: {'full' if full else 'quick'} settings ({', '.join(entries)}), "
            f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, commit {commit or '?'}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, load average {load[0]:.1f} at the start and "
            f"{os.getloadavg()[0]:.1f} at the end, {time.perf_counter() - t0:.0f} s in all. Each entry: when it "
            f"ran, the load then, its command, wall time and exit status, and the last lines it printed.\n\n")
    if not args.no_write:
        write(head, entries)
        print(f"wrote {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
