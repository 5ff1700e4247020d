"""The ``foxglove.websocket.v1`` server beside the SDK's: Foxglove's own published client library
(``@foxglove/ws-protocol`` 0.8.0 from the npm registry, run with node) connects, receives the advertised
channels and an assessment message; the frame layout and the subscription rules against the protocol's
specification (foxglove/ws-protocol, docs/spec.md)."""

from __future__ import annotations

import asyncio
import json
import struct
import time

import aiohttp
import pytest
from support.foxglove_npm import line, start_client
from support.records import make_record

from bridge_monitor.dashboard.foxglove_bridge import SCHEMAS, FoxgloveBridge
from bridge_monitor.dashboard.foxglove_v1 import SUBPROTOCOL, Subscriptions, channel_list, message_frame


def test_message_frame_is_opcode_subscription_time_payload():
    frame = message_frame(7, 1_700_000_000_123_456_789, b'{"a":1}')
    # the spec's Message Data: 1-byte opcode 0x01, uint32 LE subscription id, uint64 LE timestamp, payload
    assert frame[0] == 0x01
    assert struct.unpack_from("<I", frame, 1)[0] == 7
    assert struct.unpack_from("<Q", frame, 5)[0] == 1_700_000_000_123_456_789
    assert frame[13:] == b'{"a":1}'


def test_channels_carry_their_json_schema():
    channels = channel_list(SCHEMAS)
    assert [c["id"] for c in channels] == [1, 2, 3, 4]
    assert all(c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema" for c in channels)
    assert {c["topic"]: json.loads(c["schema"]) for c in channels} == SCHEMAS


def test_subscriptions_take_only_valid_requests():
    s = Subscriptions({1, 2})
    assert s.handle('{"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 1}, {"id": 3, "channelId": 2}]}') \
        is None
    assert s.of_channel(1) == [0] and s.of_channel(2) == [3]
    assert "already in use" in s.handle('{"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 2}]}')
    assert "bad subscription" in s.handle('{"op": "subscribe", "subscriptions": [{"id": 5, "channelId": 9}]}')
    assert "unsupported" in s.handle('{"op": "setParameters", "parameters": []}')
    assert s.handle("not json") == "not JSON"
    assert s.handle('{"op": "unsubscribe", "subscriptionIds": [0]}') is None
    assert s.of_channel(1) == [] and s.of_channel(2) == [3]


@pytest.fixture
def bridge():
    b = FoxgloveBridge("127.0.0.1", 0, 0)
    yield b
    b.stop()


def test_foxglove_client_library_gets_channels_and_an_assessment(bridge):
    rec = make_record(seq=4, mac=0.97, bridge="A")
    with start_client(f"ws://127.0.0.1:{bridge.v1_port}", "/bridge_monitor/assessment") as proc:
        try:
            assert line(proc) == {"serverInfo": "bridge_monitor"}
            advertised = line(proc)
            assert line(proc) == {"subscribed": "/bridge_monitor/assessment"}
            # the subscribe request is in flight: log until it has arrived (the server drops what no one takes)
            deadline = time.monotonic() + 10
            while not any(s.by_id for s in list(bridge.v1.clients.values())) and time.monotonic() < deadline:
                time.sleep(0.02)
            bridge.record(rec)
            got = line(proc)
            assert proc.wait(timeout=10) == 0
        finally:
            proc.kill()
    assert advertised["protocol"] == SUBPROTOCOL
    assert sorted(c["topic"] for c in advertised["channels"]) == sorted(SCHEMAS)
    assert got["ours"] and got["message"] == json.loads(json.dumps(rec.to_dict()))


async def _handshake(port: int, protocol: str) -> int:
    async with aiohttp.ClientSession() as s:
        try:
            async with s.ws_connect(f"ws://127.0.0.1:{port}/", protocols=[protocol]):
                return 101
        except aiohttp.WSServerHandshakeError as exc:
            return exc.status


def test_each_server_answers_its_own_subprotocol(bridge):
    assert asyncio.run(_handshake(bridge.v1_port, SUBPROTOCOL)) == 101
    assert asyncio.run(_handshake(bridge.v1_port, "foxglove.sdk.v1")) == 400
    assert asyncio.run(_handshake(bridge.port, "foxglove.sdk.v1")) == 101
