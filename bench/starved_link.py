"""Does a reliable link lose samples when its reader is starved of CPU, with its queue far from full?

    .venv/bin/python bench/starved_link.py [--runs 10] [--busy 3 | --share 0.25 --period 0.003] [--rate 4] [--limit 600]
                                           [--queue 1000] [--no-follow]

Each run starts the sync node (``queue_depth`` ``--queue``, reports every 0.2 s), pins it with all its threads to
the last CPU beside ``--busy`` busy loops (or, with ``--share``, lets it run only that share of every ``--period``
s and stops it for the rest: the live test's way, which takes no CPU), and replays ``bags/intact`` (4 vehicles,
13 topics at 1 kHz) at ``--rate`` with ``bag_replay``, which follows the node (``follow_limit`` ``--limit``)
unless ``--no-follow``.
Printed per run: the pass outcome, the replay's summary line (how long it waited, the most it ran ahead), and for
a dropped pass every vehicle's counters from the node's /diagnostics 2 s after the replay ended. The bag has
19 053 messages a vehicle: a vehicle ``received`` fewer had messages lost in delivery (DDS), not refused by the
node's core.
The transport and executor are the caller's (``FASTDDS_BUILTIN_TRANSPORTS``, ``BRIDGE_MONITOR_EXECUTOR``).
Runs in a domain of its own (claimed, unless ROS_DOMAIN_ID is set).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

from support.rosproc import crowd, throttle, unthrottle

from bridge_monitor.ros import demo

ROOT = Path(__file__).resolve().parents[1]


def one_run(args, executor, node, logs: Path) -> tuple[str, str, dict]:
    from diagnostic_msgs.msg import DiagnosticArray

    from bridge_monitor.ros.diagnostics import values_of
    from bridge_monitor.ros.qos import diagnostics_qos

    last, passes = {}, []

    def on(msg):
        for st in msg.status:
            if st.name.startswith("sync: vehicle_"):
                last[st.name.split(": ")[1]] = values_of(st)
            elif st.name == "sync: pass" and st.message != "waiting for a crossing":
                passes.append(st.message)

    sub = node.create_subscription(DiagnosticArray, "/diagnostics", on, diagnostics_qos())
    sync = demo.start(demo.node_command("sync", {"queue_depth": args.queue, "diagnostics_period": 0.2}),
                      logs / "sync.log")
    procs, busy = [sync], []
    try:
        end = time.monotonic() + 30
        while "assembling" not in (logs / "sync.log").read_text() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        busy = [throttle(sync.pid, args.share, args.period)] if args.share else crowd(sync.pid, args.busy)
        params = {"bag": str(ROOT / "bags" / "intact"), "rate": args.rate, "follow_limit": args.limit}
        if not args.follow:
            params["follow"] = "none"
        procs.append(demo.start(demo.node_command("bag_replay", params), logs / "bag_replay.log"))
        end = time.monotonic() + 120
        while not passes and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    finally:
        for b in busy:
            if args.share:
                unthrottle(b, sync.pid)
            else:
                b.kill()
                b.wait()
    end = time.monotonic() + 60  # the replay's summary once it is done (it plays on after the outcome)
    while len(procs) > 1 and procs[1].poll() is None and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    end = time.monotonic() + 2.0  # the node's reports after it took everything: its final counts
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    stats = {k: {a: b for a, b in v.items() if b not in ("0", "0.0")} for k, v in sorted(last.items())}
    demo.stop(procs)
    node.destroy_subscription(sub)
    summary = re.search(r"round 1 done: .*", (logs / "bag_replay.log").read_text())
    return (passes[0] if passes else "no outcome"), (summary.group(0) if summary else "no summary"), stats


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--busy", type=int, default=3, help="busy loops beside the sync node on its CPU")
    ap.add_argument("--share", type=float, default=0.0,
                    help="instead of busy loops: the share of every 12 ms the sync node runs (SIGSTOP the rest)")
    ap.add_argument("--period", type=float, default=0.003, help="with --share: its period (s)")
    ap.add_argument("--rate", type=float, default=4.0)
    ap.add_argument("--limit", type=int, default=600, help="bag_replay follow_limit (messages of a topic)")
    ap.add_argument("--queue", type=int, default=1000, help="sync queue_depth")
    ap.add_argument("--no-follow", dest="follow", action="store_false")
    args = ap.parse_args(argv)
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(demo.claim_domain())
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("starved_link_bench")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    starve = f"run share {args.share} of {args.period} s" if args.share else f"{args.busy} busy loops"
    print(f"transports {os.environ.get('FASTDDS_BUILTIN_TRANSPORTS', 'default')}, executor "
          f"{os.environ.get('BRIDGE_MONITOR_EXECUTOR', 'events')}, {starve}, rate {args.rate}, "
          f"follow {'on, limit ' + str(args.limit) if args.follow else 'off'}, queue_depth {args.queue}")
    dropped = 0
    for k in range(1, args.runs + 1):
        with tempfile.TemporaryDirectory() as tmp:
            outcome, summary, stats = one_run(args, executor, node, Path(tmp))
        ok = "complete" in outcome
        dropped += not ok
        print(f"run {k}: {outcome}\n  {summary}")
        if not ok:
            for name, v in stats.items():
                print(f"  {name}: {v}")
    print(f"dropped {dropped} of {args.runs}")
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
