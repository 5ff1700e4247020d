"""Replay race: ``bag_replay`` into a freshly started sync + estimator, many times; counts refusals.

    .venv/bin/python bench/replay_race.py [--runs 50] [--bag bags/intact] [--rate 2] [--wait 1] [--delay 0]

Each run starts ``sync`` (the bag's geometry) and ``estimator``, then at once ``bag_replay`` of the bag
(its sensor topics: the graph does not subscribe to /clock) with ``wait_for_subscribers`` and ``delay``
as given, waits for the replay to end and for the pass's
outcome in the nodes' logs: ``assessed`` (the estimator's MAC), ``refused`` (the estimator found the
pass invalid, e.g. "record starts at 20.610 m"), ``dropped`` (the sync node refused the crossing) or
``none`` (no pass at all). Prints one line per run and the counts. Runs in a private ROS domain.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor import demo
from bridge_monitor.rosbag_io import open_bag
from bridge_monitor.rosbag_io import writer as w

MODULE = "bridge_monitor.ros.bag_replay_node"


def outcome(sync_log: str, est_log: str) -> tuple[str, str]:
    if m := re.search(r"pass \d+: invalid: (.*)", est_log):
        return "refused", m.group(1)
    if m := re.search(r"pass \d+: MAC (\S+)", est_log):
        return "assessed", m.group(1)
    if m := re.search(r"pass \d+ dropped: (.*)", sync_log):
        return "dropped", m.group(1)
    return "none", ""


def one_run(k: int, args, geometry: dict, logs: Path) -> tuple[str, str]:
    d = logs / f"run{k:02d}"
    d.mkdir()
    nodes = [demo.start(demo.node_command(n, geometry if n == "sync" else None), d / f"{n}.log")
             for n in ("sync", "estimator")]  # fmt: skip
    params = {"bag": str(args.bag), "topics": args.topics, "rate": args.rate, "wait_for_subscribers": args.wait, "delay": args.delay,
              "linger": 1.0}  # fmt: skip
    replay = demo.start([*demo.node_command("sync", params)[:2], MODULE, *demo.node_command("sync", params)[3:]],
                        d / "bag_replay.log")  # fmt: skip
    try:
        replay.wait(120)
        end = time.monotonic() + 10
        while time.monotonic() < end and outcome((d / "sync.log").read_text(), (d / "estimator.log").read_text())[0] \
                in ("none", "dropped"):  # fmt: skip
            time.sleep(0.2)
    finally:
        demo.stop([replay, *nodes])
    return outcome((d / "sync.log").read_text(), (d / "estimator.log").read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--bag", type=Path, default=Path(__file__).resolve().parents[1] / "bags" / "intact")
    ap.add_argument("--rate", type=float, default=2.0, help="bag_replay rate (default 2)")
    ap.add_argument("--wait", type=int, default=1, help="bag_replay wait_for_subscribers (default 1)")
    ap.add_argument("--delay", type=float, default=0.0, help="bag_replay delay [s] (default 0)")
    ap.add_argument("--logs", type=Path, default=None)
    args = ap.parse_args()
    domain = demo.claim_domain()
    b = open_bag(args.bag)
    geometry = {"vehicle_count": int(b.custom[w.KEY_VEHICLES]), "bridge_start": float(b.custom[w.KEY_BRIDGE_START]),
                "bridge_length": float(b.custom[w.KEY_BRIDGE_LENGTH])}  # fmt: skip
    args.topics = ",".join(sorted(t for t in b.topics if t != "/clock"))  # the sync node needs no /clock
    logs = args.logs or Path(tempfile.mkdtemp(prefix="replay_race_"))
    logs.mkdir(parents=True, exist_ok=True)
    print(f"replay_race: ROS_DOMAIN_ID={domain}, {args.runs} runs of {args.bag.name} at rate {args.rate:g}, "
          f"wait_for_subscribers {args.wait}, delay {args.delay:g} s; logs in {logs}", flush=True)  # fmt: skip
    counts = Counter()
    t0 = time.monotonic()
    for k in range(1, args.runs + 1):
        kind, detail = one_run(k, args, geometry, logs)
        counts[kind] += 1
        print(f"run {k:2d}: {kind:8s} {detail}", flush=True)
    print(f"replay_race: {dict(counts)} in {time.monotonic() - t0:.0f} s; refusals {counts['refused']}, "
          f"not assessed {args.runs - counts['assessed']}")  # fmt: skip
    return 0 if counts["assessed"] == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
