"""QoS profiles of the node graph (one place, shared by every node; depths and durability from qos_table).

- sensor topics (``vehicle_<i>/*``) with ``qos:=reliable`` (publishers' default): RELIABLE, VOLATILE,
  KEEP_LAST ``SENSOR_DEPTH``; the depth covers several seconds at 1 kHz, so a subscriber that
  falls behind for a moment catches up without loss. ``qos:=sensor_data``: rclpy's
  ``qos_profile_sensor_data`` (BEST_EFFORT) with the same depth. Subscribers (sync, recorder) default to
  ``qos:=auto`` (``MatchedSubscription``): reliable, re-created best effort once a publisher on the topic
  offers only best effort, as real IMU and laser drivers do (a reliable reader gets nothing from them).
- ``bridge_monitor/pass``: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 10 (one message per crossing): an
  estimator that connects late (discovery, restart, another machine) still gets the last passes.
- results (``mac``, ``mac_per_mode``, ``mode_shapes``, ``positions``, ``assessment``, ``alarm``): RELIABLE,
  TRANSIENT_LOCAL, KEEP_LAST 1, so a dashboard that starts late gets the last result at once; the readers that
  take every result (dashboard, recorder, watch) keep up to ``RESULT_READER_DEPTH`` (100) unread ones.
- ``/clock``: RELIABLE KEEP_LAST 10 (rclpy's time source subscribes best effort, compatible).
- ``/diagnostics``: RELIABLE KEEP_LAST 10, as diagnostic_updater does.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.event_handler import QoSRequestedIncompatibleQoSInfo, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile, ReliabilityPolicy

from bridge_monitor.msgs import qos_table as Q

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


def result_qos(reader: bool = False) -> QoSProfile:
    """The results' profile; ``reader``: a subscriber's that takes every result (depth
    ``RESULT_READER_DEPTH``: several results published while it is busy are all kept; a late joiner still
    gets only the writer's last one)."""
    q = _reliable(Q.RESULT)
    if reader:
        q.depth = Q.RESULT_READER_DEPTH
    return q


def clock_qos(depth: int = Q.CLOCK.depth) -> QoSProfile:
    """``depth``: the writer's history (a bag replay's ``/clock`` keeps ``SENSOR_DEPTH``, see bag_replay_node)."""
    q = _reliable(Q.CLOCK)
    q.depth = depth
    return q


def diagnostics_qos() -> QoSProfile:
    return _reliable(Q.DIAGNOSTICS)


def offered_kind(profiles) -> str | None:
    """The subscription kind that receives from every publisher of ``profiles`` (their QoS profiles):
    ``sensor_data`` when one offers only best effort, ``reliable`` when all offer reliable, None for none."""
    kinds = [p.reliability for p in profiles]
    if not kinds:
        return None
    return "sensor_data" if ReliabilityPolicy.BEST_EFFORT in kinds else "reliable"


class MatchedSubscription:
    """A raw sensor subscription whose reliability follows ``qos`` (``auto``, ``reliable``, ``sensor_data``).

    With ``auto`` it starts reliable (lossless from reliable publishers) and ``match()`` (called by the node's
    timer) re-creates it best effort once a publisher on the topic offers only best effort: nothing is lost by
    that, since a reliable reader receives nothing from such a publisher. Otherwise the kind is fixed, and a
    publisher whose QoS is incompatible is reported through ``on_incompatible(text)``, naming the policy.
    """

    def __init__(self, node, msg_type, topic: str, callback: Callable[[bytes], None], qos: str, depth: int,
                 on_incompatible: Callable[[str], None] | None = None):
        self.node, self.msg_type, self.topic, self.callback, self.depth = node, msg_type, topic, callback, depth
        self.auto = qos == "auto"
        self.kind = "reliable" if self.auto else qos
        self.on_incompatible = on_incompatible
        self.incompatible = 0  # publishers refused so far (rcl's incompatible-QoS events)
        self.sub = self._create()

    def _create(self):
        events = SubscriptionEventCallbacks(incompatible_qos=self._incompatible)
        return self.node.create_subscription(self.msg_type, self.topic, self.callback,
                                             sensor_qos(self.kind, self.depth), event_callbacks=events, raw=True)

    def _incompatible(self, info: QoSRequestedIncompatibleQoSInfo) -> None:
        self.incompatible = info.total_count
        if self.auto and info.last_policy_kind == QoSPolicyKind.RELIABILITY:
            return  # the node's next match() switches (not from inside this subscription's own event)
        policy = QoSPolicyKind(info.last_policy_kind).name
        text = (f"{self.topic}: {info.total_count} publisher(s) with an incompatible QoS ({policy}): nothing is "
                f"received from them (this subscription is {self.kind}; qos:=auto matches best-effort drivers)")
        if self.on_incompatible is not None:
            self.on_incompatible(text)

    def match(self) -> bool:
        """With ``auto``: best effort once a publisher offers only that. Returns whether it switched."""
        if not self.auto or self.kind == "sensor_data":
            return False
        if offered_kind(p.qos_profile for p in self.node.get_publishers_info_by_topic(self.topic)) != "sensor_data":
            return False
        self.node.destroy_subscription(self.sub)
        self.kind = "sensor_data"
        self.sub = self._create()
        self.node.get_logger().info(f"{self.topic}: a publisher offers best effort only (sensor-data QoS): "
                                    "subscribed best effort")
        return True
