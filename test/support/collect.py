"""A subscriber that collects what a live graph publishes."""

from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64, Float64MultiArray

from bridge_monitor.ros.diagnostics import values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos


class Collect:
    def __init__(self, node, ns=""):
        p = f"/{ns}/bridge_monitor/" if ns else "/bridge_monitor/"
        self.node = node
        self.mac, self.per_mode, self.shapes, self.positions, self.diag = [], [], [], [], []
        self.subs = [
            node.create_subscription(Float64, p + "mac", lambda m: self.mac.append(m.data), result_qos(reader=True)),
            node.create_subscription(Float64MultiArray, p + "mac_per_mode", self.per_mode.append,
                                     result_qos(reader=True)),
            node.create_subscription(Float64MultiArray, p + "mode_shapes", self.shapes.append, result_qos(reader=True)),
            node.create_subscription(Float64MultiArray, p + "positions", self.positions.append,
                                     result_qos(reader=True)),
            node.create_subscription(
                DiagnosticArray, "/diagnostics", lambda m: self.diag.extend(m.status), diagnostics_qos()
            ),
        ]

    def statuses(self, name):
        return [s for s in self.diag if s.name == name]

    def estimates(self, name):
        """The estimator's per-pass statuses (not its 'waiting for a pass' report)."""
        return [s for s in self.statuses(name) if "sequence" in values_of(s)]

    def close(self):
        for s in self.subs:
            self.node.destroy_subscription(s)
