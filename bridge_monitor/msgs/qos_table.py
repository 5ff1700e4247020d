"""The QoS of each kind of topic, as plain data (core, no rclpy): ``ros/qos.py`` builds the rclpy profiles
from it and ``rosbag_io/writer.py`` the offered-QoS records of bags, so the two cannot drift apart."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TopicQos:
    depth: int  # KEEP_LAST depth
    latched: bool = False  # TRANSIENT_LOCAL (late joiners get the last messages) rather than VOLATILE


#: Sensor topics: the depth covers several seconds at 1 kHz, so a subscriber that falls behind for a
#: moment catches up without loss (reliable; ``qos:=sensor_data`` is best effort with the same depth).
SENSOR = TopicQos(10000)
PASS = TopicQos(10, latched=True)  # bridge_monitor/pass: one message per crossing
RESULT = TopicQos(1, latched=True)  # mac, mac_per_mode, mode_shapes, positions, assessment, alarm
#: A reader of results that must see each one (dashboard, recorder, watch) keeps this many it has not taken yet:
#: with the writer's depth alone (1), results published while its process is busy replace each other.
RESULT_READER_DEPTH = 100
CLOCK = TopicQos(10)
DIAGNOSTICS = TopicQos(10)  # as diagnostic_updater
