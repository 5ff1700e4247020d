"""Test helper process: raw subscriber + std_srvs/Trigger client driven through stdin/stdout.

    python probe.py TOPIC=pkg/msg/Type ... [SERVICE=std_srvs/srv/Trigger ...]

Prints one JSON line per 0.1 s: {"topics": {topic: [count, first_stamp_ns, last_stamp_ns,
first_wall, last_wall]}, "values": {topic: last float64 at byte 4}}. Commands on stdin:
``call SERVICE`` (prints {"call": SERVICE, "success": ..., "message": ...}), ``sends TOPIC`` (prints
{"call": "sends TOPIC", "ns": [...], "sent": [...]}: each message's stamp and the publisher's send time, its
DDS source timestamp [s, system clock], for a topic named ``sent:TOPIC=TYPE`` on the command line; the first
20 000), ``quit``.
A ``sent:`` topic gets a second subscription on a node of its own with a single-threaded executor in a thread:
the events executor cannot hand a raw callback its message info.
Stamps are read at CDR offset 4 (every stamped message here starts with one). Services named on
the command line get their client at start-up, so that discovery of both halves of the service
(request and response paths) is done before the first call: a client made at the call can see the
service ready before its response path is matched and lose the first answer, and a call such as
``toggle_paused`` cannot simply be sent again.
"""

from __future__ import annotations

import importlib
import json
import struct
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosutil import Probe  # this file's folder is on sys.path when run as a script
from std_srvs.srv import Trigger


def main() -> int:
    probe = Probe("probe", own_context=False, executor_type=EventsExecutor)  # keeps up with > 10k msg/s (raw)
    node, executor = probe.node, probe.executor
    stats: dict[str, list] = {}
    values: dict[str, float] = {}
    lock = threading.Lock()

    def stamp_ns(data: bytes) -> int:  # a stamped message's header stamp, at CDR offset 4
        sec, nsec = struct.unpack_from("<iI", data, 4)
        return sec * 1_000_000_000 + nsec

    def make_cb(topic, stamped):
        def cb(data: bytes):
            now = time.monotonic()
            ns = stamp_ns(data) if stamped else 0
            with lock:
                s = stats.setdefault(topic, [0, ns, ns, now, now])
                s[0] += 1
                s[2], s[4] = ns, now
                if not stamped and len(data) >= 12:
                    values[topic] = struct.unpack_from("<d", data, 4)[0]

        return cb

    sends: dict[str, tuple[list[int], list[float]]] = {}
    recorders: list[tuple[Probe, threading.Thread]] = []

    def send_recorder(topic: str, cls) -> None:
        rec = Probe("probe_sends")
        got = sends.setdefault(topic, ([], []))

        def cb(data: bytes, info: dict) -> None:
            ns = stamp_ns(data)
            with lock:
                if len(got[0]) < 20_000:
                    got[0].append(ns)
                    got[1].append(info["source_timestamp"] * 1e-9)

        rec.node.create_subscription(cls, topic, cb, QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE),
                                     raw=True)
        def spin() -> None:
            try:
                rec.executor.spin()
            except ExternalShutdownException:  # the context shut down at the end
                pass

        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        recorders.append((rec, spinner))

    clients = {}
    for arg in sys.argv[1:]:
        if arg.startswith("sent:"):
            topic, typ = arg[len("sent:"):].split("=")
            pkg, sub, name = typ.split("/")
            send_recorder(topic, getattr(importlib.import_module(f"{pkg}.{sub}"), name))
            continue
        topic, typ = arg.split("=")
        if typ == "std_srvs/srv/Trigger":
            clients[topic] = node.create_client(Trigger, topic)
            continue
        pkg, sub, name = typ.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{sub}"), name)
        stamped = typ != "std_msgs/msg/Float64"
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        if not stamped:  # results are latched (TRANSIENT_LOCAL): get the last one even if it came first
            qos = QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
            )
        node.create_subscription(cls, topic, make_cb(topic, stamped), qos, raw=True)
    commands: list[str] = []

    def read_stdin():
        for line in sys.stdin:
            with lock:
                commands.append(line.strip())

    threading.Thread(target=read_stdin, daemon=True).start()
    next_print = 0.0
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.01)
        with lock:
            cmd = commands.pop(0) if commands else None
        if cmd == "quit":
            break
        if cmd and cmd.startswith("sends "):
            with lock:
                ns_list, sent = sends.get(cmd.split(" ", 1)[1], ([], []))
                out = {"call": cmd, "ns": list(ns_list), "sent": list(sent)}
            print(json.dumps(out), flush=True)
        if cmd and cmd.startswith("call "):
            name = cmd.split(" ", 1)[1]
            cli = clients.setdefault(name, node.create_client(Trigger, name))
            ok = cli.wait_for_service(timeout_sec=10.0)
            res = None
            if ok:
                fut = cli.call_async(Trigger.Request())
                executor.spin_until_future_complete(fut, timeout_sec=10.0)
                res = fut.result()
            out = {"call": name, "success": bool(res and res.success), "message": res.message if res else "timeout"}
            print(json.dumps(out), flush=True)
        now = time.monotonic()
        if now >= next_print:
            next_print = now + 0.1
            with lock:
                print(json.dumps({"topics": stats, "values": values, "wall": now}), flush=True)
    for rec, spinner in recorders:  # the context first, so that its spin returns before the node goes
        rclpy.try_shutdown(context=rec.ctx)
        spinner.join(timeout=2.0)
        rec.node.destroy_node()
    probe.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
