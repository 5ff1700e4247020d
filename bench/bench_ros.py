"""Benchmark of the node graph over DDS on localhost: sync throughput, losses and MAC latency.

    .venv/bin/python bench/bench_ros.py [--qos reliable|sensor_data] [--executors events,single]

For each case (4 vehicles at 1x, 2x, 4x real time; 6 vehicles at 1x; 4 vehicles at 1x with the
speed varying +-2 %, with the defaults and with position_tail_s 0 and position_solver active_set;
``--cases`` picks some) and each sync-node
executor (``events`` = rclpy.experimental.EventsExecutor, ``single`` = rclpy's default
SingleThreadedExecutor; both with raw subscriptions), one pass of the default scenario runs
through simulator -> sync -> estimator as three processes. Printed per run: offered msg/s
(simulator, sensors + /clock), samples lost/late per the sync node's /diagnostics, whether the
pass was estimated, and the MAC latency: wall time from the simulator publishing the first sample
of the last vehicle beyond the bridge end to the MAC arriving at a subscriber in this process.
The window the estimator needs extends 1 m (``margin``) beyond the bridge, i.e. 100 ms of stream
time at 10 m/s, which is part of that latency; with a varying speed 0.5 s more (``extension``: the
set-membership position fit uses samples after the crop).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.ros import demo

#: (monitoring vehicles, rate factor, speed variation, estimator settings given to the sync and estimator nodes):
#: the last two cases vary the speed +-2 %, for which the estimator's set-membership position fit needs by default
#: 0.5 s of samples after each vehicle's crop (latency + 0.5 s); the last one fits none (position_tail_s 0) and
#: solves the fit's LP by its active set.
FAST_FIT = {"position_tail_s": 0.0, "position_solver": "active_set"}
CASES = [(4, 1.0, 0.0, {}), (4, 2.0, 0.0, {}), (4, 4.0, 0.0, {}), (6, 1.0, 0.0, {}), (4, 1.0, 0.02, {}),
         (4, 1.0, 0.02, FAST_FIT)]


def run_case(node, vehicles: int, rate: float, variation: float, est: dict, executor: str, qos: str,
             logs: Path) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64

    from bridge_monitor.ros.diagnostics import values_of
    from bridge_monitor.ros.qos import diagnostics_qos, result_qos

    ns = f"bench_{executor}_{vehicles}_{int(rate)}" + ("_var" if variation else "") + ("_fast" if est else "")
    state = {"mac_t": None, "off": None, "msg_per_s": None, "vehicles": {}, "dropped": None}

    def on_mac(_):
        if state["mac_t"] is None:
            state["mac_t"] = time.time()

    def on_diag(msg):
        for st in msg.status:
            if not st.name.startswith(ns + "/"):
                continue
            v = values_of(st)
            if st.name.endswith("simulator: pass") and "msg_per_s" in v:
                state["off"], state["msg_per_s"] = float(v["off_bridge_wall_time"]), float(v["msg_per_s"])
            elif ": vehicle_" in st.name:
                state["vehicles"][st.name.rsplit("_", 1)[1]] = v
            elif st.name.endswith("sync: pass") and "reason" in v:
                state["dropped"] = v["reason"]

    subs = [
        node.create_subscription(Float64, f"/{ns}/bridge_monitor/mac", on_mac, result_qos()),
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, diagnostics_qos()),
    ]
    env = dict(os.environ, BRIDGE_MONITOR_EXECUTOR=executor)
    over = [f"convoy.monitoring.count={vehicles}", f"convoy.speed_variation.amplitude={variation}"]
    procs = [
        demo.start(
            demo.node_command("sync", {"vehicle_count": vehicles, "qos": qos, **est}, ns), logs / f"{ns}_sync.log",
            env=env,
        ),
        demo.start(demo.node_command("estimator", {"pairing": "best", **est}, ns), logs / f"{ns}_est.log"),
    ]
    procs.append(
        demo.start(
            demo.node_command("simulator", {"set": over, "rate_factor": rate, "min_subscribers": 1, "qos": qos}, ns),
            logs / f"{ns}_sim.log",
        )
    )
    ex = node.executor_
    end = time.monotonic() + 40 + 8 / rate
    while time.monotonic() < end and procs[2].poll() is None:
        ex.spin_once(timeout_sec=0.05)
        for p, exe in zip(procs[:2], ("sync", "estimator"), strict=True):
            if p.poll() is not None and state["dropped"] is None:
                state["dropped"] = f"{exe} exited with status {p.returncode} (log in {logs})"
                end = 0
    t_stop = time.monotonic() + 3.0  # the sync node reports its final counters within a second or two
    while time.monotonic() < t_stop:
        ex.spin_once(timeout_sec=0.05)
    demo.stop(procs)
    for s in subs:
        node.destroy_subscription(s)
    vs = state["vehicles"].values()
    return {
        "vehicles": vehicles,
        "rate": rate,
        "executor": executor,
        "offered": state["msg_per_s"],
        "received": sum(int(v["received"]) for v in vs),
        "lost": sum(int(v["lost"]) for v in vs),
        "late": sum(int(v["late"]) for v in vs),
        "estimated": state["mac_t"] is not None,
        "latency_ms": (state["mac_t"] - state["off"]) * 1e3 if state["mac_t"] and state["off"] else None,
        "dropped": state["dropped"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--qos", default="reliable", choices=("reliable", "sensor_data"))
    ap.add_argument("--executors", default="events,single")
    ap.add_argument("--cases", default="", help="comma-separated case numbers (1-based, default all): "
                    + "; ".join(f"{i} = {v} vehicles {r:g}x +-{a:.0%} {e or ''}" for i, (v, r, a, e) in
                                enumerate(CASES, 1)))
    args = ap.parse_args()
    demo.claim_domain()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("bench_probe")
    node.executor_ = SingleThreadedExecutor()
    node.executor_.add_node(node)
    logs = Path(tempfile.mkdtemp(prefix="bench_ros_"))
    print(f"qos {args.qos}; logs in {logs}")
    print(
        f"{'exec':7s} {'veh':>3s} {'rate':>4s} {'offered msg/s':>13s} {'received':>9s} {'lost':>6s} {'late':>5s} "
        f"{'MAC':>4s} {'latency ms':>10s}  speed"
    )
    for executor in args.executors.split(","):
        chosen = [CASES[int(i) - 1] for i in args.cases.split(",")] if args.cases else CASES
        for vehicles, rate, variation, est in chosen:
            r = run_case(node, vehicles, rate, variation, est, executor, args.qos, logs)
            lat = f"{r['latency_ms']:.0f}" if r["latency_ms"] is not None else "-"
            offered = f"{r['offered']:.0f}" if r["offered"] else "-"
            print(
                f"{executor:7s} {vehicles:3d} {rate:4.0f} {offered:>13s} {r['received']:9d} {r['lost']:6d} "
                f"{r['late']:5d} {'yes' if r['estimated'] else 'no':>4s} {lat:>10s}  "
                + (f"+-{variation:.0%}" if variation else "constant")
                + "".join(f" {k}={v}" for k, v in est.items())
                + (f"  dropped: {r['dropped']}" if r["dropped"] else ""),
                flush=True,
            )
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
