"""A Foxglove WebSocket server of subprotocol ``foxglove.websocket.v1`` (aiohttp, no rclpy), beside the SDK's.

foxglove-sdk 0.30.3 accepts only ``foxglove.sdk.v1``; Foxglove's published client library
(``@foxglove/ws-protocol``, which Lichtblick builds on) offers only ``foxglove.websocket.v1`` and gets
HTTP 400 from it. This server speaks the older subprotocol, as the protocol's specification
(foxglove/ws-protocol, docs/spec.md) describes it, for the subset a read-only data source needs:

- on connection: ``serverInfo`` (no capabilities), then one ``advertise`` of every channel (JSON encoding,
  JSON schema);
- from the client: ``subscribe`` (``subscriptions``: ``id``, ``channelId``) and ``unsubscribe``
  (``subscriptionIds``); anything else is answered with a warning ``status`` and changes nothing;
- to the client: per subscribed message a binary *Message Data* frame: opcode 0x01, the subscription id
  (uint32, little-endian), the log time [ns since the epoch] (uint64, little-endian), the JSON payload.

No access control (as the SDK's server): keep it on 127.0.0.1 or a closed network.
"""

from __future__ import annotations

import json
import struct
import time
import uuid

from aiohttp import WSMsgType, web

from bridge_monitor.dashboard.web import LoopServer

SUBPROTOCOL = "foxglove.websocket.v1"
#: Binary opcode of a Message Data frame (server to client).
MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")  # opcode, subscription id, log time [ns]
#: Largest text message taken from a client [bytes] (a subscribe of every channel is far below it).
MAX_CLIENT_MESSAGE = 64 * 1024
_STATUS_WARNING = 1


def message_frame(subscription_id: int, log_time_ns: int, payload: bytes) -> bytes:
    """One Message Data frame: opcode, subscription id (uint32 LE), log time (uint64 LE, ns), payload."""
    return _HEADER.pack(MESSAGE_DATA, subscription_id, log_time_ns) + payload


def channel_list(schemas: dict[str, dict]) -> list[dict]:
    """The advertised channels, ids 1.. in the order of ``schemas`` (topic -> JSON schema)."""
    return [{"id": i, "topic": topic, "encoding": "json", "schemaName": topic.strip("/").replace("/", "."),
             "schema": json.dumps(schema), "schemaEncoding": "jsonschema"}
            for i, (topic, schema) in enumerate(schemas.items(), start=1)]


class Subscriptions:
    """One client's subscriptions (subscription id -> channel id), changed only by valid requests (core)."""

    def __init__(self, channel_ids: set[int]):
        self.channel_ids = channel_ids
        self.by_id: dict[int, int] = {}

    def handle(self, text: str) -> str | None:
        """Apply one client text message; returns a problem to report as a status (None: applied)."""
        try:
            msg = json.loads(text)
        except ValueError:
            return "not JSON"
        op = msg.get("op") if isinstance(msg, dict) else None
        if op == "subscribe" and isinstance(msg.get("subscriptions"), list):
            return self._subscribe(msg["subscriptions"])
        if op == "unsubscribe" and isinstance(msg.get("subscriptionIds"), list):
            for sid in msg["subscriptionIds"]:
                if isinstance(sid, int):
                    self.by_id.pop(sid, None)
            return None
        return f"unsupported message op {str(op)[:40]!r} (this server only streams its channels)"

    def _subscribe(self, subs: list) -> str | None:
        problems = []
        for s in subs:
            sid, cid = (s.get("id"), s.get("channelId")) if isinstance(s, dict) else (None, None)
            if not (isinstance(sid, int) and 0 <= sid < 2**32 and cid in self.channel_ids):
                problems.append(f"bad subscription {str(s)[:80]}")
            elif sid in self.by_id:
                problems.append(f"subscription id {sid} already in use")
            else:
                self.by_id[sid] = cid
        return "; ".join(problems) or None

    def of_channel(self, channel_id: int) -> list[int]:
        return [sid for sid, cid in self.by_id.items() if cid == channel_id]


class FoxgloveV1Server(LoopServer):
    """``foxglove.websocket.v1`` on ``host``:``port`` (0: a free one); ``log(topic, message)`` from any thread."""

    name = "foxglove-v1"

    def __init__(self, host: str, port: int, schemas: dict[str, dict], server_name: str = "bridge_monitor"):
        super().__init__(host, port)
        self.channels = channel_list(schemas)
        self._ids = {c["topic"]: c["id"] for c in self.channels}
        self.server_name = server_name
        self.session = uuid.uuid4().hex
        self.clients: dict[web.WebSocketResponse, Subscriptions] = {}

    def log(self, topic: str, message: dict) -> None:
        """Send ``message`` (JSON-able) on ``topic`` to every subscription of it (thread-safe)."""
        payload = json.dumps(message, allow_nan=False).encode()
        self.call(self._send, self._ids[topic], time.time_ns(), payload)

    async def _bind(self) -> None:
        app = web.Application()
        app.router.add_get("/", self._websocket)
        await self._serve(app)

    async def _close(self) -> None:
        for ws in list(self.clients):
            await ws.close()
        await super()._close()

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(protocols=(SUBPROTOCOL,), max_msg_size=MAX_CLIENT_MESSAGE, heartbeat=20.0)
        ready = ws.can_prepare(request)
        if not ready.ok or ready.protocol != SUBPROTOCOL:
            return web.Response(status=400, text=f"400: offer the WebSocket subprotocol {SUBPROTOCOL}\n")
        await ws.prepare(request)
        await ws.send_str(json.dumps({"op": "serverInfo", "name": self.server_name, "capabilities": [],
                                      "metadata": {}, "sessionId": self.session}))
        await ws.send_str(json.dumps({"op": "advertise", "channels": self.channels}))
        subs = self.clients[ws] = Subscriptions(set(self._ids.values()))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    problem = subs.handle(msg.data)
                    if problem:
                        await ws.send_str(json.dumps({"op": "status", "level": _STATUS_WARNING, "message": problem}))
                elif msg.type == WSMsgType.ERROR:
                    break
        finally:
            self.clients.pop(ws, None)
        return ws

    def _send(self, channel_id: int, log_time_ns: int, payload: bytes) -> None:
        for ws, subs in list(self.clients.items()):
            for sid in subs.of_channel(channel_id):
                if not ws.closed:
                    self.loop.create_task(self._send_frame(ws, message_frame(sid, log_time_ns, payload)))

    async def _send_frame(self, ws: web.WebSocketResponse, frame: bytes) -> None:
        try:
            await ws.send_bytes(frame)
        except (ConnectionError, RuntimeError):  # the client went away meanwhile
            self.clients.pop(ws, None)
