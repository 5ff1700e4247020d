"""/diagnostics helpers: DiagnosticStatus names are ``<node fully-qualified name>: <task>``
(without the leading slash, so graphs in different namespaces stay apart)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from bridge_monitor.ros.qos import diagnostics_qos

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
TOPIC = "/diagnostics"


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)  # full precision: dashboards can compare exactly
    return str(v)


class Diagnostics:
    def __init__(self, node, hardware_id: str = "bridge_monitor"):
        self.node = node
        self.prefix = node.get_fully_qualified_name().lstrip("/")
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, TOPIC, diagnostics_qos())

    def status(self, task: str, level, message: str, values: dict) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=bytes([level]) if isinstance(level, int) else level,
            name=f"{self.prefix}: {task}",
            message=message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()],
        )

    def publish(self, statuses: list[DiagnosticStatus]) -> None:
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)


def level_of(status: DiagnosticStatus) -> int:
    lv = status.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)


def values_of(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def received_counts(msg: DiagnosticArray, node: str):
    """(vehicle number, topic kind, messages taken) of each per-vehicle status of the sync node ``node`` in
    ``msg`` (the node's name as its statuses carry it: ``sync``, ``convoy_a/sync``), from its ``received_<kind>``
    values."""
    prefix = f"{node.strip('/')}: vehicle_"
    for st in msg.status:
        if st.name.startswith(prefix) and st.name[len(prefix):].isdigit():
            vehicle = int(st.name[len(prefix):])
            for key, value in values_of(st).items():
                if key.startswith("received_") and value.isdigit():
                    yield vehicle, key[len("received_"):], int(value)
