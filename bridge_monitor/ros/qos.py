"""QoS profiles of the node graph (one place, shared by every node; depths and durability from qos_table).

- sensor topics (``vehicle_<i>/*``) with ``qos:=reliable`` (default): RELIABLE, VOLATILE,
  KEEP_LAST ``SENSOR_DEPTH``; the depth covers several seconds at 1 kHz, so a subscriber that
  falls behind for a moment catches up without loss. ``qos:=sensor_data``: rclpy's
  ``qos_profile_sensor_data`` (BEST_EFFORT) with the same depth.
- ``bridge_monitor/pass``: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 10 (one message per crossing): an
  estimator that connects late (discovery, restart, another machine) still gets the last passes.
- results (``mac``, ``mac_per_mode``, ``mode_shapes``, ``positions``): RELIABLE, TRANSIENT_LOCAL,
  KEEP_LAST 1, so a dashboard that starts late gets the last result at once.
- ``/clock``: RELIABLE KEEP_LAST 10 (rclpy's time source subscribes best effort, compatible).
- ``/diagnostics``: RELIABLE KEEP_LAST 10, as diagnostic_updater does.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bridge_monitor import qos_table as Q

SENSOR_DEPTH = Q.SENSOR.depth


def sensor_qos(kind: str, depth: int = SENSOR_DEPTH) -> QoSProfile:
    """``depth``: the reader queue bound (the sync node's and the recorder's ``queue_depth``)."""
    reliability = ReliabilityPolicy.RELIABLE if kind == "reliable" else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=reliability,
        durability=DurabilityPolicy.VOLATILE,
    )


def _reliable(q: Q.TopicQos) -> QoSProfile:
    """RELIABLE, KEEP_LAST ``q.depth``; TRANSIENT_LOCAL when ``q.latched`` (late joiners get the last ones)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=q.depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.latched else DurabilityPolicy.VOLATILE,
    )


def pass_qos() -> QoSProfile:
    return _reliable(Q.PASS)


def result_qos() -> QoSProfile:
    return _reliable(Q.RESULT)


def clock_qos() -> QoSProfile:
    return _reliable(Q.CLOCK)


def diagnostics_qos() -> QoSProfile:
    return _reliable(Q.DIAGNOSTICS)
