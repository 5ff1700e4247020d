"""``recorder``: record a convoy's sensor topics to a rosbag2 bag (MCAP, zstd, metadata v9).

For vehicles with the pip install and no ``ros2 bag``. Raw subscriptions (no deserialisation)
to ``vehicle_<i>/{imu,laser,odom}`` (relative: resolved in the node's namespace; other names with the
``imu_topic``, ``laser_topic``, ``odom_topic`` parameters, as the sync node's), ``/clock`` and the
estimator's ``bridge_monitor/assessment`` records (signed ones stay verifiable: the bytes are kept as sent).
Topics are stored under the names as given (by default the convoy-relative ones, as ``simulate --out``
writes them, so a recording replays into any namespace; a van driver's names are read back with
``assess --route --topic-map``). The bag directory holds ``<name>_<k>.mcap`` files and one
``metadata.yaml`` that is rewritten each time a file is closed: splitting by size or duration
closes files as it goes, and SIGINT/SIGTERM close the open one. The open file is written into
the subdirectory ``<name>_<k>/`` until it is closed; if the recorder itself is killed, every
closed file stays readable and ``rosbag_io`` recovers the open one's complete chunks.
A crash of the publishers does nothing to the bag: the recorder keeps recording.
"""

from __future__ import annotations

import struct
import sys
import time
from pathlib import Path

from rclpy.subscription import Subscription
from rosbags.rosbag2.errors import WriterError

from bridge_monitor.msgs import record_message
from bridge_monitor.msgs import sensors as messages
from bridge_monitor.ros import qos as graph_qos
from bridge_monitor.ros.message_types import message_class
from bridge_monitor.ros.params import Spec, StartupError, declare, guard, qos_spec, sensor_topic_specs, usage
from bridge_monitor.ros.runtime import run_main
from bridge_monitor.rosbag_io import writer as bagw
from bridge_monitor.rosbag_io.split_writer import BagFiles

EXE = "recorder"


def _nonempty(v):
    return None if str(v).strip() else "bag must name the output directory"


SPECS = [
    Spec("bag", "", "output bag directory (must not exist)", read_only=True, check=_nonempty),
    Spec("vehicle_count", 4, "monitoring vehicles to record (vehicle_1 .. vehicle_<n>)", 1, 1000, read_only=True),
    *sensor_topic_specs(),
    Spec("clock", True, "record /clock too", read_only=True),
    Spec("results", True, "record bridge_monitor/assessment too (assess of the bag checks them)", read_only=True),
    qos_spec(subscriber=True),
    Spec("queue_depth", graph_qos.SENSOR_DEPTH, "KEEP_LAST depth of each subscription (messages DDS holds for the "
         "recorder while it writes)", 1, 1_000_000, read_only=True),
    Spec("scenario", "", "scenario name or YAML path stored in the bag's metadata (bridge geometry for assess)",
         read_only=True),
    Spec("bridge_start", -1.0, "bridge start [m] stored in the metadata; -1 = from scenario", -1.0, 1e6,
         read_only=True),
    Spec("bridge_length", -1.0, "bridge length [m] stored in the metadata; -1 = from scenario", -1.0, 1e6,
         read_only=True),
    Spec("max_bag_size", 2**32, "split when the open file reaches this many bytes (bounds the file's in-memory "
         "chunk index); 0 = never", 0, 2**62, read_only=True),
    Spec("max_bag_duration", 0.0, "split after this much message time [s]; 0 = never", 0.0, 1e9, read_only=True),
    Spec("timestamp", "header", "message log time: header (the message's stamp) or receive (node clock)",
         choices=("header", "receive"), read_only=True),
    Spec("progress_period", 5.0, "wall time [s] between progress log lines", 0.1, 3600.0, read_only=True),
]  # fmt: skip

TOPICS = ("  vehicle_<i>/imu, vehicle_<i>/laser, vehicle_<i>/odom for i = 1..vehicle_count (names: *_topic "
          "parameters, stored as given); /clock; bridge_monitor/assessment")
HELP = usage(EXE, "Record a convoy's sensor topics (raw, no deserialisation) to a rosbag2 MCAP bag; Ctrl-C closes it.",
             SPECS, TOPICS)

_STAMP = struct.Struct("<iI")


class Recorder:
    def __init__(self):
        from rclpy.node import Node

        self.node = node = Node("recorder")
        p = self.p = declare(node, SPECS)
        guard(node, SPECS)  # every parameter is read-only; use_sim_time (the stamps' clock) is fixed too
        out = Path(p["bag"])
        if out.exists():
            raise StartupError(f"bag {out} exists already; not overwriting it")
        custom = {bagw.KEY_FORMAT: bagw.FORMAT_VERSION, bagw.KEY_VEHICLES: str(p["vehicle_count"])}
        bs, bl = p["bridge_start"], p["bridge_length"]
        if p["scenario"]:
            from bridge_monitor.simulation.scenario import load_scenario

            sc = load_scenario(p["scenario"], overrides=[])
            custom[bagw.KEY_SCENARIO] = sc.to_yaml()
            bs = sc.bridge_start if bs < 0 else bs
            bl = sc["bridge.length"] if bl < 0 else bl
        if bs >= 0 and bl > 0:
            custom[bagw.KEY_BRIDGE_START] = repr(float(bs))
            custom[bagw.KEY_BRIDGE_LENGTH] = repr(float(bl))
        sensor = bagw.offered_qos("sensor_data" if p["qos"] == "sensor_data" else "reliable")
        topics = []
        if p["clock"]:
            topics.append((messages.CLOCK_TOPIC, messages.CLOCK_TYPE, bagw.clock_qos()))
        for i in range(1, p["vehicle_count"] + 1):
            for kind in messages.SENSOR_KINDS:
                topics.append((p[f"{kind}_topic"].format(i=i), messages.MSG_TYPES[kind], sensor))
        if p["results"]:
            topics.append((record_message.TOPIC, record_message.TYPE, bagw.result_qos()))
        try:
            self.files = BagFiles(out, custom, topics)
            self.files.open_next()
        except (WriterError, OSError) as exc:
            raise StartupError(f"cannot create bag {out}: {exc}") from None
        self.max_size = p["max_bag_size"]
        self.max_ns = round(p["max_bag_duration"] * 1e9)
        self.header_time = p["timestamp"] == "header"
        self.received = 0
        self.clock = node.get_clock()
        self.subs: list[Subscription | graph_qos.MatchedSubscription] = []
        for topic, typ, _ in topics:
            if topic in (record_message.TOPIC, messages.CLOCK_TOPIC):
                qos = graph_qos.result_qos(reader=True) if topic == record_message.TOPIC else graph_qos.sensor_qos(
                    "reliable", p["queue_depth"])  # /clock too gets the deep queue: nothing lost while a file closes
                self.subs.append(node.create_subscription(message_class(typ), topic, self._callback(topic), qos,
                                                          raw=True))
            else:
                self.subs.append(graph_qos.MatchedSubscription(
                    node, message_class(typ), topic, self._callback(topic), p["qos"], p["queue_depth"],
                    on_incompatible=lambda text: node.get_logger().error(text, throttle_duration_sec=5.0)))
        self.started = time.monotonic()
        node.create_timer(p["progress_period"], self._progress)
        if p["qos"] == "auto":
            node.create_timer(0.5, self._match_qos)
        node.get_logger().info(f"recording {len(topics)} topics to {out}")

    def _match_qos(self) -> None:
        for sub in self.subs:
            if isinstance(sub, graph_qos.MatchedSubscription):
                sub.match()

    def _callback(self, topic: str):
        files = self.files

        def cb(data: bytes) -> None:
            if self.header_time:
                sec, nsec = _STAMP.unpack_from(data, 4)  # every recorded type starts with a stamp
                t = sec * 1_000_000_000 + nsec
            else:
                t = self.clock.now().nanoseconds
            if (self.max_ns and files.first_ns is not None and t - files.first_ns >= self.max_ns) or (
                self.max_size and files.count & 255 == 0 and files.size() >= self.max_size
            ):
                self._split()
            files.write(topic, t, data)
            self.received += 1

        return cb

    def _split(self) -> None:
        self.files.close_current()
        self.files.open_next()
        self.node.get_logger().info(f"split: file {self.files.index} opened")

    def _progress(self) -> None:
        rate = self.received / max(1e-9, time.monotonic() - self.started)
        self.node.get_logger().info(f"{self.received} messages recorded ({rate:.0f} msg/s average)")

    def close(self) -> None:
        self.files.close_current()
        self.node.get_logger().info(
            f"closed {self.files.path}: {self.received} messages in {len(self.files.closed)} file(s)"
        )


def _record(rec: Recorder, runner) -> int:
    """Record until SIGINT/SIGTERM, take what DDS has delivered already (at most 2 s), close the bag."""
    try:
        runner.spin()
        drain_until = time.monotonic() + 2.0
        while time.monotonic() < drain_until:
            before = rec.received
            runner.spin_for(0.1)
            if rec.received == before:
                break
    finally:
        rec.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_main(EXE, Recorder, HELP, argv, spin=_record)


if __name__ == "__main__":
    sys.exit(main())
