"""What each way of spinning an rclpy executor costs: memory kept per call, CPU per message, pacing waits per second.

    .venv/bin/python bench/spin_cost.py [--calls 4000] [--messages 4000] [--reps 8]

The figures behind ``Runner.spin_for`` and ``Runner.spin`` (bridge_monitor/ros/runtime.py; docs/reliability.md,
"Soak"), in this process on its own ROS domain:

1. bytes kept per call (tracemalloc, after 200 calls of warm-up) of ``spin_until_future_complete`` with one
   future kept for every call and with a fresh one each, and of ``spin_once``, for the EventsExecutor and the
   SingleThreadedExecutor, each call with a 0.1 ms timeout and nothing to do;
2. CPU time per message [us] of draining ``--messages`` queued raw messages (one node publishes to itself,
   an empty callback) with 1 s slices of ``spin_until_future_complete`` against ``spin_once`` in a loop
   (``Runner.spin_for``), EventsExecutor, best and median of ``--reps`` alternating runs;
3. the waits per second of the simulator's pacing at real time (``Pacer`` with an instant publisher over one
   pass of the default scenario): one ``spin_for`` call each.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.ros import demo


def _idle_calls(ex) -> dict:
    """The three ways of one idle call of executor ``ex`` (0.1 ms timeout)."""
    from rclpy.task import Future

    kept = Future()
    return {
        "spin_until_future_complete, one future": lambda: ex.spin_until_future_complete(kept, timeout_sec=1e-4),
        "spin_until_future_complete, fresh future": lambda: ex.spin_until_future_complete(Future(), timeout_sec=1e-4),
        "spin_once": lambda: ex.spin_once(timeout_sec=1e-4),
    }


def kept_per_call(calls: int) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    for make in (EventsExecutor, SingleThreadedExecutor):
        ex = make()
        ways = _idle_calls(ex)
        own = tracemalloc.Filter(False, tracemalloc.__file__)
        for name, call in ways.items():
            tracemalloc.start()
            for _ in range(200):
                call()
            before = tracemalloc.take_snapshot().filter_traces([own])
            for _ in range(calls):
                call()
            after = tracemalloc.take_snapshot().filter_traces([own])
            tracemalloc.stop()
            grown = sum(s.size_diff for s in after.compare_to(before, "filename"))
            print(f"{make.__name__:24s} {name:42s} {grown / calls:+7.1f} B kept per call", flush=True)
        ex.shutdown()


def cpu_per_message(count: int, reps: int) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.task import Future
    from std_msgs.msg import Float64

    from bridge_monitor.ros.runtime import Runner

    q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=count, reliability=ReliabilityPolicy.RELIABLE)
    node = rclpy.create_node("spin_cost")
    got: list[int] = []
    node.create_subscription(Float64, "spin_cost", lambda raw: got.append(1), q, raw=True)
    pub = node.create_publisher(Float64, "spin_cost", q)
    ex = EventsExecutor()
    ex.add_node(node)
    ways = {"1 s slices of spin_until_future_complete": lambda: ex.spin_until_future_complete(Future(),
                                                                                              timeout_sec=1.0),
            "spin_once in a loop (Runner.spin_for)": lambda: Runner(ex).spin_for(1.0)}
    data = b"\x00\x01\x00\x00" + bytes(8)  # a Float64's CDR
    time.sleep(1.0)  # discovery of its own publisher
    cpu: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(reps):
        for name, spin in ways.items():
            got.clear()
            for _ in range(count):
                pub.publish(data)
            c = time.process_time()
            while len(got) < count:
                spin()
            cpu[name].append((time.process_time() - c) / count * 1e6)
    for name, v in cpu.items():
        print(f"{name:42s} CPU per message: best {min(v):.1f} us, median {statistics.median(v):.1f} us", flush=True)
    best = {n: min(v) for n, v in cpu.items()}
    a, b = best.values()
    print(f"ratio (best): {b / a:.2f}")
    ex.shutdown()
    node.destroy_node()


def pacing_waits() -> None:
    from bridge_monitor.msgs import sensors as messages
    from bridge_monitor.ros.pacing import Pacer
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    stream = list(messages.sensor_stream(simulate(load_scenario("intact")).pass_data, clock=True))
    now = [0.0]
    pacer = Pacer(1.0, clock=lambda: now[0])
    waits = 0
    for t, *_ in stream:
        if (d := pacer.delay(t)) > 0:
            waits += 1
            now[0] += d  # an instant publisher: each wait ends at its deadline
    span = (stream[-1][0] - stream[0][0]) / 1e9
    print(f"pacing: {len(stream)} messages over {span:.3f} s of stamps, {waits} waits: {waits / span:.0f} per second")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=4000, help="calls per way for the memory figure (default 4000)")
    ap.add_argument("--messages", type=int, default=4000, help="messages per drain (default 4000, <= 5000)")
    ap.add_argument("--reps", type=int, default=8, help="drains per way (default 8)")
    args = ap.parse_args()
    demo.claim_domain()
    import rclpy

    rclpy.init()
    try:
        kept_per_call(args.calls)
        cpu_per_message(args.messages, args.reps)
    finally:
        rclpy.try_shutdown()
    pacing_waits()
    return 0


if __name__ == "__main__":
    sys.exit(main())
