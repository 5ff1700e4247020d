"""The sync node's memory when it stalls and catches up: is the step a soak sees under load bounded?

    .venv/bin/python bench/stall_memory.py [--passes 10] [--stall 3] [--stall-passes 2,4,6,8] [--long 12]
                                           [--trace T1,T2] [--json]

Starts the sync node (default parameters, ``queue_depth`` 10000), publishes ``--passes`` simulated crossings
(``intact``, 4 vehicles at 1 kHz, 12 000 msg/s) back to back at real time from this process, and in the
middle of each crossing of ``--stall-passes`` stops the sync node (SIGSTOP) for ``--stall`` seconds, as a
loaded machine does when another process takes the core; the publisher goes on, so the node's DDS reader
queues fill with ``stall`` x 1000 samples a topic and it catches up after SIGCONT. ``--long`` seconds
(0: none) stop it once more in the last crossing: past the queue depth (10 s at 1 kHz), so samples are lost
and that crossing is refused. VmRSS is sampled every 0.25 s; printed: the RSS at the end of every crossing,
the completed and refused crossings (with reasons). A bounded step: the RSS rises at the first stall and the
later equal stalls add (almost) nothing. Runs in the caller's ROS_DOMAIN_ID (a private one unless given).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from flood import Sampler, _crossings
from soak import node_env

from bridge_monitor.msgs import sensors as m
from bridge_monitor.ros import demo


def _stop_for(pid: int, seconds: float, log: list) -> None:
    os.kill(pid, signal.SIGSTOP)
    log.append((time.monotonic(), "stop", seconds))
    threading.Timer(seconds, lambda: (os.kill(pid, signal.SIGCONT), log.append((time.monotonic(), "cont", 0)))).start()


def run(args) -> dict:
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, Range

    from bridge_monitor.ros.qos import sensor_qos
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    logs = Path(tempfile.mkdtemp(prefix="stall_"))
    p = simulate(load_scenario("intact")).pass_data
    sync = demo.start(demo.node_command("sync"), logs / "sync.log", env=node_env("sync", logs, args.trace))
    rclpy.init()
    while "assembling crossings" not in (logs / "sync.log").read_text() and sync.poll() is None:
        time.sleep(0.05)
    sampler = Sampler(sync.pid)
    sampler.start()
    node = rclpy.create_node("stall_bench")
    types = {"imu": Imu, "laser": Range, "odom": Odometry}
    pubs = {t: node.create_publisher(types[k], t, sensor_qos("reliable"))
            for i in range(1, 5) for k, t in m.vehicle_topics(i).items()}
    end = time.monotonic() + 30
    while not all(x.get_subscription_count() for x in pubs.values()) and time.monotonic() < end:
        time.sleep(0.05)
    per_pass = sum(1 for _ in m.sensor_stream(p, clock=False))  # messages of one crossing
    stalls = {k * per_pass + per_pass // 2: args.stall for k in args.stall_passes if 0 <= k < args.passes}
    if args.long > 0:
        stalls[(args.passes - 1) * per_pass + per_pass // 3] = args.long
    events, ends = [], []
    try:
        time.sleep(1.0)
        for k, (t, topic, _, data) in enumerate(_crossings(p, args.passes)):  # encoded as published
            if k in stalls:
                _stop_for(sync.pid, stalls[k], events)
            if k and k % per_pass == 0:
                ends.append(len(sampler.samples))
            if not k & 63:
                rclpy.spin_once(node, timeout_sec=max(0.0, (t - time.monotonic_ns()) / 1e9))
            pubs[topic].publish(data)
        time.sleep(max(args.long, args.stall) + 5.0)  # the last stop ends, the node catches up, the window closes
        ends.append(len(sampler.samples))
    finally:
        os.kill(sync.pid, signal.SIGCONT)
        sampler.stop.set()
        node.destroy_node()
        codes = demo.stop([sync])
        rclpy.try_shutdown()
    text = (logs / "sync.log").read_text()
    mb = [x for _, x in sampler.samples]
    return {
        "stall_s": args.stall, "stall_passes": list(args.stall_passes), "long_s": args.long,
        "rss_start_mb": mb[0] if mb else None,
        "rss_after_pass_mb": [mb[i - 1] for i in ends if 0 < i <= len(mb)],
        "rss_peak_mb": max(mb, default=None),
        "complete": [int(x) for x in re.findall(r"pass (\d+): complete", text)],
        "dropped": re.findall(r"pass \d+ dropped: (.*)", text),
        "sync_exit": codes[0],
        "logs": str(logs),
        "trace": (logs / "sync.trace").read_text() if (logs / "sync.trace").exists() else None,
    }


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--passes", type=int, default=10)
    ap.add_argument("--stall", type=float, default=3.0, help="seconds each stop of --stall-passes lasts")
    ap.add_argument("--stall-passes", type=_ints, default=[2, 4, 6, 8], help="0-based crossings stopped once each")
    ap.add_argument("--long", type=float, default=12.0, help="one stop past the queue depth in the last crossing")
    ap.add_argument("--trace", metavar="T1,T2", help="tracemalloc snapshots in the sync node at these seconds "
                    "from its start; the diff is printed")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.passes < 1 or args.stall <= 0 or args.long < 0:
        ap.error("--passes must be >= 1, --stall > 0, --long >= 0")
    if "ROS_DOMAIN_ID" not in os.environ:
        demo.claim_domain()
    res = run(args)
    print(f"sync RSS at start {res['rss_start_mb']:.1f} MB, peak {res['rss_peak_mb']:.1f} MB")
    print("after each crossing: " + " ".join(f"{x:.1f}" for x in res["rss_after_pass_mb"]) + " MB")
    print(f"stopped {res['stall_s']:g} s in crossings {res['stall_passes']} (0-based)"
          + (f", {res['long_s']:g} s in the last" if res["long_s"] else ""))
    print(f"complete: {res['complete']}; dropped: {res['dropped']}; sync exit {res['sync_exit']}")
    if res["trace"]:
        print(res["trace"])
    if args.json:
        print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
