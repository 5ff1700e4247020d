"""Where ``bag_replay`` into the sync node tops out: per-message CPU of each side, in one process.

    .venv/bin/python bench/replay_ceiling.py [--messages 60000]

The messages are one simulated pass of the default scenario (4 vehicles: imu, laser and odom at 1 kHz,
12 000 sensor messages per second of stream time), as the simulator publishes them and as a bag holds
them. Measured, CPU time (``time.process_time``) per message:

- ``publish``: bag_replay's inner loop, ``Publisher.publish(bytes)`` of the recorded CDR, with nobody
  subscribed (rcl + Fast DDS serialisation-free write, no network);
- ``publish + take``: the same with a RELIABLE raw subscription in this process spun by an
  EventsExecutor (what the sync node's subscriptions are), callback doing nothing: rclpy's cost to
  hand over a message, both sides;
- ``sync core``: the sync node's callback work without rclpy: CDR decode and ``PassAssembler.add_*``.

A sensor message costs the sync node (take + core) and bag_replay (publish), each in its own
process; at 12 000 messages per stream second the larger of the two bounds the replay speed:
ceiling = 1 / (12 000 x per-message CPU) x real time, on a core of its own.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.msgs.sensors import sensor_stream
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.sync.config import AssemblerConfig
from bridge_monitor.sync.passes import PassAssembler, sensor_messages

RATE_1X = 12_000  # sensor messages per second of stream time: 4 vehicles x 3 topics x 1 kHz


def _stream(n: int):
    pd = simulate(load_scenario(None)).pass_data
    msgs = list(sensor_stream(pd, clock=False))
    return pd, (msgs * (n // len(msgs) + 1))[:n]


def core_us(pd, msgs) -> float:
    """The sync node's callback work per message without rclpy [us] (one pass, fed once)."""
    one = list(sensor_stream(pd, clock=False))
    asm = PassAssembler(AssemblerConfig(len(pd.vehicles), pd.bridge_start, pd.bridge_length))
    items = list(sensor_messages(one, len(pd.vehicles)))
    t = time.process_time()
    for i, kind, data in items:
        asm.add_message(i, kind, data)
    return (time.process_time() - t) / len(items) * 1e6


def rclpy_us(msgs) -> tuple[float, float]:
    """(publish alone, publish + take by a raw subscription) per message [us]."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from bridge_monitor.ros import demo
    from bridge_monitor.ros.message_types import message_class

    demo.claim_domain()
    rclpy.init()
    node = rclpy.create_node("replay_ceiling")
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    types = {topic: typ for _, topic, typ, _ in msgs}
    pubs = {topic: node.create_publisher(message_class(typ), "/ceiling" + topic, qos) for topic, typ in types.items()}
    plan = [(pubs[topic].publish, bytes(data)) for _, topic, _, data in msgs]
    t = time.process_time()
    for publish, data in plan:
        publish(data)
    alone = (time.process_time() - t) / len(plan) * 1e6
    got = [0]

    def count(_data) -> None:
        got[0] += 1

    subs = [node.create_subscription(message_class(typ), "/ceiling" + topic, count, qos, raw=True)
            for topic, typ in types.items()]
    ex = EventsExecutor()
    ex.add_node(node)
    end = time.monotonic() + 10
    while any(p.get_subscription_count() == 0 for p in pubs.values()) and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    batch = 2000  # publish in batches of what the subscriptions' depth holds, then take them
    t = time.process_time()
    for k in range(0, len(plan), batch):
        for publish, data in plan[k:k + batch]:
            publish(data)
        end = time.monotonic() + 10
        while got[0] < min(k + batch, len(plan)) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    both = (time.process_time() - t) / len(plan) * 1e6
    lost = len(plan) - got[0]
    for s in subs:
        node.destroy_subscription(s)
    node.destroy_node()
    rclpy.shutdown()
    if lost:
        print(f"warning: {lost} messages not taken within 10 s", file=sys.stderr)
    return alone, both


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=60_000)
    args = ap.parse_args()
    pd, msgs = _stream(args.messages)
    core = core_us(pd, msgs)
    alone, both = rclpy_us(msgs)
    take = both - alone
    sync = take + core
    print(f"per message CPU: publish {alone:.1f} us, take (raw, EventsExecutor) {take:.1f} us, "
          f"sync core {core:.1f} us ({args.messages} messages)")
    for name, us in (("bag_replay (publish)", alone), ("sync node (take + core)", sync)):
        print(f"  {name:26s} {us:6.1f} us/msg -> ceiling {1e6 / us:8.0f} msg/s = {1e6 / us / RATE_1X:5.1f}x real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
