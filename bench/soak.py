"""Soak benchmark: the node graph and the dashboard at real time for a long run, intact and seized passes alternating.

    .venv/bin/python bench/soak.py [--minutes 10] [--sample 30] [--pause 1.0] [--warm-up S]
                                   [--history URL | --postgres] [--trace 60,180]

simulator (scenario ``intact,support_fixed``, passes forever, real time) -> sync -> estimator (with a
history database) and the web dashboard reading the same history, as four processes on this session's
own ROS domain, and a subscriber here that collects every assessment record. The history is an SQLite
file in the log directory by default; ``--history postgresql://...`` uses that database, ``--postgres``
a private PostgreSQL server started for the run (``test/support/postgres.py``, as the tests do). Every
``--sample`` seconds the resident set size (VmRSS) of each node is read from /proc and the dashboard's
``/api/snapshot`` is fetched (as a page would). At the end it prints, and exits 1 unless all hold:

- passes: the sequences assessed and the ones missing, with the sync node's reason for each pass
  it dropped (from its log); the dashboard shows the last one;
- identical passes give identical MACs: the noise-free scenarios repeat bit for bit with shifted
  stamps, so every intact pass must give one MAC and every seized one another (the offline core's,
  computed here first);
- RSS per node: first, last, max and the least-squares slope in MB/hour over the samples after the
  warm-up (``--warm-up``, default 10 min or a fifth of the run when that is shorter; start-up
  allocations and the allocator's first steps excluded).

``--trace T1,T2,...`` sets ``BRIDGE_MONITOR_TRACEMALLOC`` for every node (``bridge_monitor/ros/memtrace.py``):
each writes the Python allocation sites grown most between its snapshots at T1 and each later time [s]
to ``<logs>/<node>.trace``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
import urllib.request
from contextlib import ExitStack, contextmanager
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.ros import demo

SCENARIOS = ("intact", "support_fixed")
WARM_UP_S = 600.0  # RSS samples before this are start-up, not growth (runs shorter than 5 * this: a fifth)


def rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def slope_mb_per_hour(samples: list[tuple[float, float]], warm_up_s: float) -> float | None:
    """Least-squares slope of (seconds, MB) samples taken at or after ``warm_up_s``, in MB/hour."""
    late = [(t, m) for t, m in samples if t >= warm_up_s]
    if len(late) < 3:
        return None
    t, m = np.array(late).T
    return float(np.polyfit(t, m, 1)[0] * 3600.0)


def offline_macs() -> dict[str, float]:
    from bridge_monitor.estimation import estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    return {s: float(estimate(simulate(load_scenario(s)).pass_data).mac_mean) for s in SCENARIOS}


def dashboard_latest(url: str | None) -> int | None:
    """The sequence of the last pass the dashboard at ``url`` shows (None: not serving or no pass yet)."""
    if url is None:
        return None
    try:
        with urllib.request.urlopen(url + "api/snapshot", timeout=10) as r:
            snap = json.load(r)
    except (OSError, ValueError):
        return None
    seqs = [b["latest"]["sequence"] for b in snap.get("bridges", []) if b.get("latest")]
    return max(seqs, default=None)


def served_url(log: Path) -> str | None:
    """The URL the dashboard logged once it serves (None before)."""
    m = demo.DASHBOARD_URL.search(log.read_text()) if log.exists() else None
    return m.group(1) if m else None


def node_env(name: str, logs: Path, trace: str | None) -> dict | None:
    """The environment of node ``name``: this one, with allocation tracing into ``<logs>/<name>.trace`` if asked."""
    if not trace:
        return None
    return os.environ | {"BRIDGE_MONITOR_TRACEMALLOC": str(logs / f"{name}.trace"),
                         "BRIDGE_MONITOR_TRACEMALLOC_AT": trace}


def start_nodes(history: str, pause: float, logs: Path, trace: str | None) -> dict:
    """sync, estimator and dashboard, then the simulator (it waits for the sync node's subscriptions)."""
    params = {
        "sync": {},
        "estimator": {"history": history},
        "dashboard": {"history": history, "port": 0},
        "simulator": {"scenario": ",".join(SCENARIOS), "passes": 0, "rate_factor": 1.0,
                      "pause_between_passes": pause, "min_subscribers": 1},
    }
    return {name: demo.start(demo.node_command(name, p, "soak"), logs / f"{name}.log", env=node_env(name, logs, trace))
            for name, p in params.items()}


def run(args, history: str, logs: Path) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from bridge_monitor.msgs import record_message
    from bridge_monitor.ros.qos import result_qos

    expected = offline_macs()
    print("offline MACs: " + ", ".join(f"{s} {m:.6f}" for s, m in expected.items()), flush=True)
    rclpy.init()
    node = rclpy.create_node("soak_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    records = []
    node.create_subscription(JointState, "/soak/" + record_message.TOPIC,
                             lambda raw: records.append(record_message.from_cdr(raw)), result_qos(), raw=True)
    procs = start_nodes(history, args.pause, logs, args.trace)
    rss = {name: [] for name in procs}
    load: list[float] = []  # 1-min load average at each sample
    url = shown = None
    t0 = time.monotonic()
    next_sample, end, died = 0.0, args.minutes * 60.0, None
    try:
        while (now := time.monotonic() - t0) < end and died is None:
            ex.spin_once(timeout_sec=0.2)
            if now >= next_sample:
                for name, p in procs.items():
                    if p.poll() is not None:
                        died = f"{name} exited with status {p.returncode} (log in {logs})"
                    elif (m := rss_mb(p.pid)) is not None:
                        rss[name].append((now, m))
                load.append(os.getloadavg()[0])
                url = url or served_url(logs / "dashboard.log")
                shown = dashboard_latest(url)
                sizes = "  ".join(f"{n} {s[-1][1]:.0f} MB" for n, s in rss.items() if s)
                print(f"{now / 60:6.1f} min  load {load[-1]:5.1f}  {len(records):4d} assessed  dashboard {shown}  "
                      f"{sizes}", flush=True)
                next_sample += args.sample
        settle = time.monotonic() + 5.0  # the record of a pass finished just before the stop
        while time.monotonic() < settle:
            ex.spin_once(timeout_sec=0.1)
        shown = dashboard_latest(url)
    finally:
        codes = demo.stop(list(procs.values()))
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"load average (1 min) over the samples: mean {np.mean(load):.1f}, min {min(load):.1f}, max {max(load):.1f}")
    return report(records, expected, rss, died, codes, args, logs, shown)


def report(records, expected, rss, died, codes, args, logs, shown) -> int:
    ok = died is None
    minutes, warm_up = args.minutes, warm_up_s(args)
    by_state = {}
    for r in records:
        by_state.setdefault(r.state, set()).add(r.mac_mean)
    sequences = [r.sequence for r in records]
    log = (logs / "sync.log").read_text().splitlines()
    dropped = [line.split("]: ", 1)[-1] for line in log if " dropped: " in line]
    numbers = [int(m.group(1)) for d in dropped if (m := re.match(r"pass (\d+) dropped", d))]
    gaps = sorted(set(range(1, max(sequences + numbers, default=0) + 1)) - set(sequences))  # dropped ones too
    macs = {round(float(r.mac_mean), 12) for r in records if r.valid}
    want = {round(m, 12) for m in expected.values()}
    print(f"\nsoak {minutes:g} min at real time, scenarios {', '.join(SCENARIOS)} alternating; logs in {logs}")
    print(f"assessed {len(records)} passes (sequences 1..{max(sequences, default=0)}), missing {len(gaps)}, "
          f"invalid {sum(not r.valid for r in records)}")
    print(f"dropped by the sync node: {len(dropped)}")
    for d in dropped:
        print(f"  sync: {d}")
    print(f"distinct MACs {len(macs)}: {sorted(macs)}; offline {sorted(want)}")
    last = max(sequences, default=None)
    print(f"dashboard shows pass {shown} as the latest (last assessed: {last})")
    ok &= not gaps and bool(records) and macs <= want and all(r.valid for r in records) and shown == last
    print(f"RSS slope: least squares over the samples from {warm_up / 60:g} min on")
    print(f"{'node':10s} {'first MB':>9s} {'last MB':>8s} {'max MB':>7s} {'slope MB/h':>11s} {'samples':>8s}")
    for name, s in rss.items():
        if not s:
            continue
        slope = slope_mb_per_hour(s, warm_up)
        print(f"{name:10s} {s[0][1]:9.1f} {s[-1][1]:8.1f} {max(m for _, m in s):7.1f} "
              f"{'-' if slope is None else f'{slope:+.2f}':>11s} {len(s):8d}")
    if died:
        print(f"FAILED: {died}")
    print(f"exit codes at the stop: {codes}")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def warm_up_s(args) -> float:
    return args.warm_up if args.warm_up is not None else min(WARM_UP_S, args.minutes * 60.0 / 5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="run time (default 10; 60 by hand)")
    ap.add_argument("--sample", type=float, default=30.0, help="RSS sample period [s] (default 30)")
    ap.add_argument("--pause", type=float, default=1.0, help="sim time between passes [s] (default 1)")
    ap.add_argument("--warm-up", type=float, default=None,
                    help="RSS samples before this [s] are left out of the slope (default 600, or a fifth of the run)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--history", help="history database URL or file (default: an SQLite file in the log directory)")
    where.add_argument("--postgres", action="store_true",
                       help="the history in a private PostgreSQL server started for the run (initdb, pg_ctl)")
    ap.add_argument("--trace", metavar="T1,T2", help="tracemalloc snapshots in every node at these seconds; "
                    "the diffs go to <logs>/<node>.trace")
    args = ap.parse_args()
    if args.trace:
        from bridge_monitor.ros import memtrace

        try:
            memtrace.parse_at(args.trace)
        except ValueError as exc:
            ap.error(f"--trace: {exc}")
    demo.claim_domain()  # this process's own ROS domain, LOCALHOST discovery
    logs = Path(tempfile.mkdtemp(prefix="soak_"))
    with ExitStack() as stack:
        history = args.history or str(logs / "history.sqlite")
        if args.postgres:
            history = stack.enter_context(postgres_database())
        print(f"history {history}", flush=True)
        return run(args, history, logs)


@contextmanager
def postgres_database():
    """A fresh database's URL on a private PostgreSQL server started here (stopped and removed afterwards)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support import postgres

    where = postgres.bindir()
    if where is None:
        raise SystemExit("soak: error: --postgres: initdb and pg_ctl not found (apt-get install postgresql)")
    server = postgres.Server(where, durable=True)
    server.start()
    try:
        yield server.database()
    finally:
        server.stop()


if __name__ == "__main__":
    sys.exit(main())
