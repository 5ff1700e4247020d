"""The office's own rclpy subscriber: counts what reaches it on the results, pass and sensor topics.

Run inside the office namespace; prints one JSON object (counts and the MAC values) on SIGINT/SIGTERM.
Raw subscriptions: nothing is decoded but the MAC.
"""

import json
import signal
import struct
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, Float64MultiArray

from bridge_monitor.ros.qos import diagnostics_qos, pass_qos, result_qos, sensor_qos

TOPICS = {
    "bridge_monitor/mac": (Float64, result_qos(reader=True)),
    "bridge_monitor/pass": (Float64MultiArray, pass_qos()),
    "vehicle_1/imu": (Imu, sensor_qos("reliable")),
    "/diagnostics": (DiagnosticArray, diagnostics_qos()),
}


def main() -> int:
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("office_probe")
    counts = dict.fromkeys(TOPICS, 0)
    macs = []

    def on(topic):
        def cb(data: bytes):
            counts[topic] += 1
            if topic == "bridge_monitor/mac":
                macs.append(struct.unpack_from("<d", data, 4)[0])  # CDR header, then the float64

        return cb

    for topic, (cls, qos) in TOPICS.items():
        node.create_subscription(cls, topic, on(topic), qos, raw=True)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps({"counts": counts, "macs": macs}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
