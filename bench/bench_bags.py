"""Bag benchmarks: bag_replay throughput into the sync node, and offline assessment time.

    python bench/bench_bags.py                  # both parts, bags/intact (4 vehicles)
    python bench/bench_bags.py --rates 1 2 4 6  # replay rates to try
    python bench/bench_bags.py --offline-only

Replay: for each rate, the sync node (4 vehicles) and a /diagnostics listener run as separate
processes; bag_replay plays the bag at that rate. Printed: achieved speed (bag time / wall time,
from bag_replay's own log), msg/s, the samples the sync node received / expected, its lost and
late counts from /diagnostics, and whether it published the pass (no loss: the pass is complete).
Offline: ``read_passes`` + ``estimate`` of one pass in-process (best of N), and the
``bridge-monitor assess BAG`` command's wall time including interpreter start-up.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LISTENER = r"""
import sys, time, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init()
n = rclpy.create_node("bench_listener")
last = {}
def cb(msg):
    for s in msg.status:
        if s.name.startswith("sync: vehicle_"):
            last[s.name] = {kv.key: kv.value for kv in s.values}
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
n.create_subscription(DiagnosticArray, "/diagnostics", cb, qos)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end and rclpy.ok():
    rclpy.spin_once(n, timeout_sec=0.1)
    if sys.stdin.closed:
        break
for k in sorted(last):
    print(k, " ".join(f"{a}={b}" for a, b in sorted(last[k].items())), flush=True)
"""


def node(module, **params):
    cmd = [sys.executable, "-m", f"bridge_monitor.ros.{module}", "--ros-args"]
    for k, v in params.items():
        v = ("true" if v else "false") if isinstance(v, bool) else (repr(v) if isinstance(v, float) else v)
        cmd += ["-p", f"{k}:={v}"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def bench_replay(bag: Path, rates: list[float]) -> None:
    from bridge_monitor.rosbag_io import open_bag
    from bridge_monitor.rosbag_io import writer as w

    b = open_bag(bag)
    n = int(b.custom[w.KEY_VEHICLES])
    expected = {i: sum(b.counts[f"vehicle_{i}/{k}"] for k in ("imu", "laser", "odom")) for i in range(1, n + 1)}
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.update(env)
    print(f"bag_replay of {bag} ({n} vehicles, {b.message_count} messages, {(b.end_ns - b.start_ns) / 1e9:.2f} s)")
    print(f"{'rate':>5} {'achieved':>9} {'msg/s':>8} {'sync received/expected':>24} {'lost':>5} {'late':>5}  pass")
    for rate in rates:
        sync = node("sync_node", vehicle_count=n, bridge_start=float(b.custom[w.KEY_BRIDGE_START]),
                    bridge_length=float(b.custom[w.KEY_BRIDGE_LENGTH]), diagnostics_period=0.2)  # fmt: skip
        wait = (b.end_ns - b.start_ns) / 1e9 / rate + 12.0
        listener = subprocess.Popen([sys.executable, "-c", LISTENER, str(wait)], stdout=subprocess.PIPE, text=True)
        try:
            rep = node("bag_replay_node", bag=str(bag), rate=float(rate), wait_for_subscribers=1, linger=1.0,
                       topics=",".join(t for t in b.topics if t != "/clock"))  # fmt: skip
            _, err = rep.communicate(timeout=300)
            m = re.search(r"done: (\d+) messages, ([\d.]+) s of bag time in ([\d.]+) s \(([\d.]+)x", err)
            diag, _ = listener.communicate(timeout=wait + 30)
        finally:
            sync.terminate()
            _, sync_err = sync.communicate(timeout=30)
        got = {int(x.group(1)): x.group(2) for x in re.finditer(r"sync: vehicle_(\d+) (.*)", diag)}
        vals = {i: dict(kv.split("=", 1) for kv in s.split()) for i, s in got.items()}
        received = sum(int(v.get("received", 0)) for v in vals.values())
        lost = sum(int(v.get("lost", 0)) for v in vals.values())
        late = sum(int(v.get("late", 0)) for v in vals.values())
        published = "published" in sync_err
        if m:
            count, wall, speed = int(m.group(1)), float(m.group(3)), float(m.group(4))
            print(f"{rate:>5g} {speed:>8.2f}x {count / wall:>8.0f} {received:>12}/{sum(expected.values()):<11} "
                  f"{lost:>5} {late:>5}  {'yes' if published else 'NO'}")  # fmt: skip
        else:
            print(f"{rate:>5g} replay failed: {err.strip().splitlines()[-1:]}")
        if not published:
            print(f"      sync: {sync_err.strip().splitlines()[-1:]}")


def bench_offline(bag: Path, repeat: int) -> None:
    from bridge_monitor.estimation import EstimatorConfig, estimate
    from bridge_monitor.rosbag_io import read_passes

    best, mac = None, None
    for _ in range(repeat):
        t = time.perf_counter()
        passes = read_passes(bag)
        mac = estimate(passes[0], EstimatorConfig(), None).mac_mean
        dt = time.perf_counter() - t
        best = dt if best is None else min(best, dt)
    print(f"offline read_passes + estimate of one pass ({bag.name}): best {best:.3f} s of {repeat} (MAC {mac:.12f})")
    exe = Path(sys.executable).with_name("bridge-monitor")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bridge_monitor.cli"]
    with tempfile.TemporaryDirectory():
        t = time.perf_counter()
        res = subprocess.run([*cmd, "assess", str(bag)], capture_output=True, text=True)
        dt = time.perf_counter() - t
    if res.returncode == 0:
        print(f"`bridge-monitor assess {bag.relative_to(ROOT)}`: {dt:.3f} s wall including interpreter start-up")
    else:
        print(f"`bridge-monitor assess` not available here (exit {res.returncode}: {res.stderr.strip()[-120:]})")


def _rate(text: str) -> float:
    try:
        r = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.01 <= r <= 1000.0:
        raise argparse.ArgumentTypeError(f"rate {r:g} is outside bag_replay's range 0.01..1000")
    return r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", type=Path, default=ROOT / "bags" / "intact")
    ap.add_argument("--rates", type=_rate, nargs="+", default=[1.0, 2.0, 4.0],
                    help="bag_replay rate factors, 0.01..1000 (its parameter's range)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--offline-only", action="store_true")
    args = ap.parse_args()
    bench_offline(args.bag, args.repeat)
    if not args.offline_only:
        bench_replay(args.bag, args.rates)
    return 0


if __name__ == "__main__":
    sys.exit(main())
