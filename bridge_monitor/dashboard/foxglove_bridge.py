"""The dashboard's Foxglove WebSocket server (foxglove-sdk, no rclpy): the results as JSON channels.

Channels (JSON-encoded, each with a JSON schema, so Foxglove and Lichtblick plot them without a ROS
install): ``/bridge_monitor/mac`` (one message per valid pass: bridge, pass, averaged MAC, state,
threshold, first natural frequency, energy share), ``/bridge_monitor/assessment`` (every record, the
fields of docs/history.md), ``/bridge_monitor/alarm`` (each bridge's alarm state) and ``/diagnostics``
(the graph's statuses).
The SDK's server speaks the ``foxglove.sdk.v1`` subprotocol; beside it, on a port of its own,
``foxglove_v1.FoxgloveV1Server`` serves the same channels in the older ``foxglove.websocket.v1`` (what
Foxglove's published client library and Lichtblick offer). Neither has access control.
"""

from __future__ import annotations

from bridge_monitor.records.record import AssessmentRecord

_NUMBER = {"type": ["number", "null"]}
_STRING = {"type": ["string", "null"]}
SCHEMAS = {
    "/bridge_monitor/mac": {"type": "object", "properties": {
        "bridge_id": _STRING, "sequence": {"type": "integer"}, "mac_mean": _NUMBER, "state": _STRING,
        "threshold": _NUMBER, "mac": {"type": "array", "items": {"type": "number"}}, "f1_hz": _NUMBER,
        "band_share": _NUMBER}},
    "/bridge_monitor/assessment": {"type": "object", "properties": {
        "bridge_id": _STRING, "sequence": {"type": "integer"}, "valid": {"type": "boolean"}, "state": _STRING,
        "reason": _STRING, "mac_mean": _NUMBER, "mac": {"type": "array", "items": {"type": "number"}},
        "positions_m": {"type": "array", "items": {"type": "number"}},
        "mode_shapes": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
        "f1_hz": _NUMBER, "speed_mps": _NUMBER, "band_share": _NUMBER}},
    "/bridge_monitor/alarm": {"type": "object", "properties": {
        "bridges": {"type": "array", "items": {"type": "object", "properties": {
            "bridge_id": _STRING, "state": _STRING, "sequence": _STRING, "test": _STRING}}}}},
    "/diagnostics": {"type": "object", "properties": {
        "status": {"type": "array", "items": {"type": "object", "properties": {
            "name": _STRING, "level": {"type": "integer"}, "message": _STRING}}}}},
}


def mac_message(r: AssessmentRecord) -> dict:
    return {"bridge_id": r.bridge_id, "sequence": r.sequence, "mac_mean": r.mac_mean, "state": r.state,
            "threshold": r.threshold, "mac": list(r.mac), "f1_hz": r.f1_hz, "band_share": r.band_share}


def alarm_message(alarms: dict[str, dict]) -> dict:
    return {"bridges": [{"bridge_id": b} | a for b, a in sorted(alarms.items())]}


class FoxgloveBridge:
    """A foxglove-sdk WebSocket server on ``host``:``port`` (0: a free one) with the channels above, and the
    ``foxglove.websocket.v1`` server on ``host``:``v1_port`` (0: a free one; None: none) with the same."""

    def __init__(self, host: str, port: int, v1_port: int | None = None):
        import foxglove  # only when the Foxglove server is on

        from bridge_monitor.dashboard.foxglove_v1 import FoxgloveV1Server

        self.v1 = None if v1_port is None else FoxgloveV1Server(host, v1_port, SCHEMAS)
        self.v1_port = None if self.v1 is None else self.v1.start()
        try:
            self.server = foxglove.start_server(name="bridge_monitor", host=host, port=port)
        except BaseException:
            if self.v1 is not None:
                self.v1.stop()
            raise
        self.port = self.server.port
        self.channels = {topic: foxglove.Channel(topic, schema=schema) for topic, schema in SCHEMAS.items()}

    def _log(self, topic: str, message: dict) -> None:
        self.channels[topic].log(message)
        if self.v1 is not None:
            self.v1.log(topic, message)

    def record(self, r: AssessmentRecord) -> None:
        self._log("/bridge_monitor/assessment", r.to_dict())
        if r.valid:
            self._log("/bridge_monitor/mac", mac_message(r))

    def alarms(self, alarms: dict[str, dict]) -> None:
        self._log("/bridge_monitor/alarm", alarm_message(alarms))

    def diagnostics(self, statuses: list[dict]) -> None:
        self._log("/diagnostics", {"status": statuses})

    def stop(self) -> None:
        self.server.stop()
        if self.v1 is not None:
            self.v1.stop()
