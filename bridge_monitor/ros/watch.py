"""A dashboard: subscribes to ``bridge_monitor/mac`` and ``/diagnostics`` of one graph and prints
one line per pass (scenario, MAC per mode, mean, state) or per dropped pass (vehicle, reason).

Used by ``bridge-monitor watch`` and by the demo's fourth process. /diagnostics is shared by all
graphs on a domain; statuses are kept when their node's namespace equals ``namespace``.
"""

from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Float64

from bridge_monitor.ros.diagnostics import ERROR, level_of, values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos


def _node_namespace(status_name: str) -> tuple[str, str]:
    """'g1/estimator: estimate' -> ('/g1', 'estimator')."""
    path = status_name.split(": ", 1)[0]
    ns, _, node = path.rpartition("/")
    return "/" + ns.strip("/"), node


def normalise_namespace(ns: str) -> str:
    return "/" + ns.strip("/")


class WatchNode(Node):
    def __init__(self, namespace: str = "/", as_json: bool = False, out=None):
        ns = normalise_namespace(namespace)
        super().__init__("watch", namespace=ns)
        self.ns = ns
        self.as_json = as_json
        self.out = out or sys.stdout
        self.scenarios: dict[int, str] = {}
        self.macs: list[float] = []  # values seen on bridge_monitor/mac
        self.lines = 0
        self._seen: set[tuple[str, int]] = set()
        self._pending: list[tuple[float, str, object, dict]] = []  # lines waiting for their scenario name
        self.create_timer(0.2, self._flush)
        self.create_subscription(Float64, "bridge_monitor/mac", self._on_mac, result_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, diagnostics_qos())

    def _on_mac(self, msg: Float64) -> None:
        self.macs.append(msg.data)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            ns, _ = _node_namespace(st.name)
            if ns != self.ns:
                continue
            task = st.name.split(": ", 1)[-1]
            vals = values_of(st)
            if task == "pass" and "scenario" in vals:
                self.scenarios[int(vals["sequence"])] = vals["scenario"]
            elif task == "estimate" and "sequence" in vals:
                self._line("estimate", st, vals)
            elif task == "pass" and level_of(st) == level_of_error() and "reason" in vals:
                self._line("dropped", st, vals)

    def _line(self, kind: str, st, vals: dict) -> None:
        seq = int(vals["sequence"])
        if (kind, seq) in self._seen:  # the nodes repeat their last status periodically
            return
        self._seen.add((kind, seq))
        self._pending.append((time.monotonic(), kind, st, vals))
        self._flush()

    def _flush(self) -> None:
        """Print pending lines once the simulator named their scenario (or after 2 s without)."""
        now = time.monotonic()
        while self._pending:
            t, kind, st, vals = self._pending[0]
            if int(vals["sequence"]) not in self.scenarios and now - t < 2.0:
                return
            self._pending.pop(0)
            self._print(kind, st, vals)

    def _print(self, kind: str, st, vals: dict) -> None:
        seq = int(vals["sequence"])
        scenario = self.scenarios.get(seq, "?")
        modes = [
            float(vals[k])
            for k in sorted((k for k in vals if k.startswith("mac_mode_")), key=lambda k: int(k.rsplit("_", 1)[1]))
        ]
        rec = {
            "kind": kind,
            "sequence": seq,
            "scenario": scenario,
            "state": vals.get("state", "dropped"),
            "mac": modes,
            "mac_mean": float(vals["mac_mean"]) if vals.get("mac_mean") else None,
            "reason": vals.get("reason", ""),
            "vehicle": vals.get("vehicle", ""),
            "wall_time": time.time(),
            "level": level_of(st),
        }
        self.lines += 1
        if self.as_json:
            print(json.dumps(rec), file=self.out, flush=True)
        elif kind == "dropped":
            print(f"pass {seq:3d}  {scenario:16s}  DROPPED  {rec['reason']}", file=self.out, flush=True)
        elif rec["mac_mean"] is None:
            print(f"pass {seq:3d}  {scenario:16s}  {rec['state']}: {rec['reason']}", file=self.out, flush=True)
        else:
            per = " ".join(f"{m:.6f}" for m in modes)
            print(
                f"pass {seq:3d}  {scenario:16s}  MAC per mode [{per}]  mean {rec['mac_mean']:.6f}  {rec['state']}",
                file=self.out,
                flush=True,
            )


def level_of_error() -> int:
    return ERROR[0] if isinstance(ERROR, (bytes, bytearray)) else int(ERROR)


def run(namespace: str = "/", count: int = 0, timeout: float = 0.0, as_json: bool = False) -> int:
    """Watch until ``count`` pass lines (0 = forever), ``timeout`` s (0 = none), or SIGINT/SIGTERM.
    Returns 0, or 1 when the timeout expired before ``count`` lines."""
    import signal

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from bridge_monitor.ros.params import Runner

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor()
    runner = Runner(executor)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, runner.stop)
    node = WatchNode(namespace, as_json)
    executor.add_node(node)
    end = time.monotonic() + timeout if timeout > 0 else None
    code = 0
    try:
        while not runner.stopped and not (count and node.lines >= count):
            if end is not None and time.monotonic() > end:
                code = 1
                break
            runner.spin_for(0.1)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return code
