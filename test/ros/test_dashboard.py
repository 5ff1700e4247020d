"""The dashboard node with real clients: aiohttp over HTTP and WebSocket, a real record over real DDS.

The token: 401 without it (logged), 200 with it, for the page, the snapshot and the WebSocket. A record the
probe publishes on bridge_monitor/assessment (an offline assessment, encoded as the estimator encodes it)
reaches an open WebSocket as a live event with the same values, bit for bit, and a Foxglove-protocol client
subscribed to the dashboard's /bridge_monitor/mac channel.
"""

from __future__ import annotations

import asyncio
import json
import re
import socket
import struct
import subprocess
import threading
import time
import urllib.request

import aiohttp
import pytest
from sensor_msgs.msg import JointState
from support.dashboard import start_dashboard

from bridge_monitor.msgs import record_message
from bridge_monitor.records.record import build_record, crossing
from bridge_monitor.ros import demo
from bridge_monitor.ros.qos import result_qos

pytestmark = pytest.mark.ros
TOKEN = "s3cret-token"


async def _status(session, url, **kw) -> int:
    async with session.get(url, **kw) as r:
        await r.read()
        return r.status


async def _token_checks(url: str) -> dict:
    async with aiohttp.ClientSession() as s:
        out = {"page": await _status(s, url), "page_token": await _status(s, url + f"?token={TOKEN}"),
               "snapshot_bearer": await _status(s, url + "api/snapshot", headers={"Authorization": f"Bearer {TOKEN}"}),
               "wrong": await _status(s, url + "?token=nope"),
               "static": await _status(s, url + f"static/uPlot.iife.min.js?token={TOKEN}"),
               "unknown_static": await _status(s, url + f"static/..%2Fweb.py?token={TOKEN}")}
        async with aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True)) as page:  # as a browser does
            out["page_then_files"] = [await _status(page, url + f"?token={TOKEN}"),
                                      await _status(page, url + "static/dashboard.js")]
        async with s.post(url + f"api/snapshot?token={TOKEN}") as r:
            out["post"] = r.status
        try:
            async with s.ws_connect(url + "ws"):
                out["ws"] = 101
        except aiohttp.WSServerHandshakeError as exc:
            out["ws"] = exc.status
        async with s.ws_connect(url + "ws", headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
            out["ws_token"] = json.loads((await ws.receive(timeout=10)).data)["type"]
    return out


def test_token_guards_page_snapshot_and_websocket(graph, tmp_path):
    url = start_dashboard(graph, {"token": TOKEN})
    got = asyncio.run(_token_checks(url))
    assert got == {"page": 401, "page_token": 200, "snapshot_bearer": 200, "wrong": 401, "static": 200,
                   "unknown_static": 404, "page_then_files": [200, 200], "post": 405, "ws": 401,
                   "ws_token": "snapshot"}, got
    end = time.monotonic() + 30  # the node logs each refusal as it answers it; wait for the third, then count
    while graph.log_text().count("no valid token (401)") < 3 and time.monotonic() < end:
        time.sleep(0.05)
    assert graph.log_text().count("no valid token (401)") == 3, graph.log_text()


def test_dashboard_reads_a_postgresql_history_at_start(graph, offline, pg_url):
    """The dashboard's history parameter takes a URL: the passes stored there are on the page from the start,
    and the log names the URL."""
    import dataclasses

    from bridge_monitor.history import History

    pd, a = offline("intact")
    rec = build_record(a, crossing(pd, "north"))
    with History(pg_url) as h:
        for k in range(3):
            h.keep(dataclasses.replace(rec, sequence=k + 1, exit_ns=rec.exit_ns + k * 10**9))
    url = start_dashboard(graph, {"history": pg_url})
    with urllib.request.urlopen(url + "api/snapshot", timeout=30) as r:
        (bridge,) = json.loads(r.read())["bridges"]
    assert bridge["bridge_id"] == "north" and bridge["latest"]["sequence"] == 3
    assert f"history {pg_url}: 3 records" in graph.log_text()


def test_dashboard_started_before_the_first_writer_waits_for_the_tables(graph, offline, pg_url):
    """An empty PostgreSQL database (the office's shared history before any estimator wrote to it) is no
    startup error for the dashboard, a reader: it serves the page, says it waits, and reads the passes once a
    writer has created the tables (a soak with ``--postgres`` found it exiting 2 instead)."""
    import dataclasses

    from bridge_monitor.history import History

    url = start_dashboard(graph, {"history": pg_url})
    with urllib.request.urlopen(url + "api/snapshot", timeout=30) as r:
        assert json.loads(r.read())["bridges"] == []
    assert "an empty database" in graph.log_text() and "read once a writer has created them" in graph.log_text()
    pd, a = offline("intact")
    rec = build_record(a, crossing(pd, "north"))
    with History(pg_url) as h:
        for k in range(2):
            h.keep(dataclasses.replace(rec, sequence=k + 1, exit_ns=rec.exit_ns + k * 10**9))
    end, bridges = time.monotonic() + 30, []
    while not bridges and time.monotonic() < end:
        with urllib.request.urlopen(url + "api/snapshot", timeout=30) as r:
            bridges = json.loads(r.read())["bridges"]
        time.sleep(0.1)
    assert [b["latest"]["sequence"] for b in bridges] == [2], bridges
    assert f"history {pg_url}: 2 records" in graph.log_text()
    assert graph.log_text().count("read once a writer has created them") == 1  # said once, not every period


def test_a_taken_port_is_one_line_and_exit_2():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = subprocess.run(demo.node_command("dashboard", {"port": port}), capture_output=True, text=True, timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0] == f"dashboard: error: cannot serve on 127.0.0.1:{port}: address already in use"


async def _live_events(url: str, publish, want: int, timeout: float) -> list[dict]:
    events = []
    async with aiohttp.ClientSession() as s, s.ws_connect(url + "ws") as ws:
        events.append(json.loads((await ws.receive(timeout=10)).data))
        publish()
        end = time.monotonic() + timeout
        while sum(e["type"] == "record" for e in events) < want and time.monotonic() < end:
            msg = await ws.receive(timeout=max(0.1, end - time.monotonic()))
            events.append(json.loads(msg.data))
    return events


def test_websocket_delivers_a_record_published_over_dds(probe, graph, offline):
    pd, a = offline("intact")
    rec = build_record(a, crossing(pd, "probe_bridge"))
    url = start_dashboard(graph, {})
    pub = probe.create_publisher(JointState, "/bridge_monitor/assessment", result_qos())
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 20), graph.log_text()

        def publish():
            pub.publish(record_message.to_cdr(rec))
            probe.spin_until(lambda: False, 0.2)

        events = asyncio.run(_live_events(url, publish, 1, 20))
    finally:
        probe.destroy_publisher(pub)
    assert events[0]["type"] == "snapshot" and events[0]["bridges"] == []
    live = next(e for e in events if e["type"] == "record")
    assert live["bridge_id"] == "probe_bridge" and live["latest"]["mac_mean"] == rec.mac_mean
    assert live["latest"]["mac"] == list(rec.mac) and live["point"] == [rec.exit_ns / 1e9, rec.mac_mean, rec.sequence]
    assert [m["mac"] for m in live["shapes"]["modes"]] == list(rec.mac)


async def _foxglove_mac(port: int, publish) -> tuple[list[str], dict]:
    """A Foxglove-protocol client (subprotocol foxglove.sdk.v1): subscribe to /bridge_monitor/mac, get one message.
    A client offering only the older foxglove.websocket.v1 is refused (HTTP 400)."""
    async with aiohttp.ClientSession() as s:
        try:
            async with s.ws_connect(f"ws://127.0.0.1:{port}/", protocols=["foxglove.websocket.v1"]):
                raise AssertionError("the old subprotocol was accepted")
        except aiohttp.WSServerHandshakeError as exc:
            assert exc.status == 400
    async with aiohttp.ClientSession() as s, s.ws_connect(f"ws://127.0.0.1:{port}/",
                                                          protocols=["foxglove.sdk.v1"]) as ws:
        channels = {}
        while "/bridge_monitor/mac" not in channels:
            msg = json.loads((await ws.receive(timeout=10)).data)
            if msg["op"] == "advertise":
                channels |= {c["topic"]: c for c in msg["channels"]}
        mac = channels["/bridge_monitor/mac"]
        await ws.send_str(json.dumps({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": mac["id"]}]}))
        await asyncio.sleep(0.5)
        publish()
        while True:
            frame = await ws.receive(timeout=20)
            if frame.type == aiohttp.WSMsgType.BINARY:
                break
        opcode, sub = frame.data[0], struct.unpack_from("<I", frame.data, 1)[0]
        assert (opcode, sub, mac["encoding"]) == (1, 5, "json")  # message data, our subscription, JSON
        return sorted(channels), json.loads(frame.data[13:])  # after opcode, subscription id, log time


def _npm_client_assessment(port: int, probe, publish) -> dict:
    """``@foxglove/ws-protocol`` (node) on the foxglove.websocket.v1 server: subscribed to the assessments, the
    record published (again every 0.5 s: the subscription may still be on its way) until one arrives."""
    from support.foxglove_npm import line, start_client

    with start_client(f"ws://127.0.0.1:{port}", "/bridge_monitor/assessment") as proc:
        try:
            assert line(proc) == {"serverInfo": "bridge_monitor"}
            assert {c["topic"] for c in line(proc)["channels"]} >= {"/bridge_monitor/assessment"}
            assert line(proc) == {"subscribed": "/bridge_monitor/assessment"}
            got: list = []
            reader = threading.Thread(target=lambda: got.append(line(proc)), daemon=True)
            reader.start()
            end = time.monotonic() + 30
            while reader.is_alive() and time.monotonic() < end:
                publish()
                probe.spin_until(lambda: False, 0.5)
            assert got and got[0]["ours"], (got, proc.stderr.read() if proc.poll() is not None else "")
            return got[0]["message"]
        finally:
            proc.kill()


def test_foxglove_client_gets_the_mac_channel(probe, graph, offline):
    pd, a = offline("intact")
    rec = build_record(a, crossing(pd, "fox_bridge"))
    graph.start("dashboard", {"port": 0, "foxglove": True, "foxglove_port": 0, "foxglove_v1_port": 0})
    url = demo.dashboard_url(graph.procs[-1], graph.logs[-1])
    assert url, graph.log_text()
    port = int(re.search(r"foxglove at ws://127\.0\.0\.1:(\d+)", graph.log_text()).group(1))
    v1_port = int(re.search(r"foxglove \(foxglove\.websocket\.v1\) at ws://127\.0\.0\.1:(\d+)",
                            graph.log_text()).group(1))
    pub = probe.create_publisher(JointState, "/bridge_monitor/assessment", result_qos())
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 20), graph.log_text()
        topics, got = asyncio.run(_foxglove_mac(port, lambda: pub.publish(record_message.to_cdr(rec))))
        from_library = _npm_client_assessment(v1_port, probe, lambda: pub.publish(record_message.to_cdr(rec)))
    finally:
        probe.destroy_publisher(pub)
    # Foxglove's own client library (npm, foxglove.websocket.v1) gets the same record over DDS
    assert from_library["bridge_id"] == "fox_bridge" and from_library["mac"] == list(rec.mac)
    assert from_library["sequence"] == rec.sequence and from_library["mac_mean"] == rec.mac_mean
    assert topics == ["/bridge_monitor/alarm", "/bridge_monitor/assessment", "/bridge_monitor/mac", "/diagnostics"]
    assert got == {"bridge_id": "fox_bridge", "sequence": rec.sequence, "mac_mean": rec.mac_mean, "state": rec.state,
                   "threshold": rec.threshold, "mac": list(rec.mac), "f1_hz": rec.f1_hz, "band_share": rec.band_share}
    assert rec.f1_hz is not None and rec.band_share is not None  # read from the pass, carried through DDS


def test_a_long_history_is_served_from_its_newest_page_and_read_to_the_end(graph, tmp_path):
    """history_page 100 of 250 stored records: the page is served after the newest 100 (one bounded query),
    the older 150 follow in the background, and the snapshot ends with all 250, the newest as the latest."""
    from support.records import make_record

    from bridge_monitor.history import HistoryWriter

    db = tmp_path / "h.sqlite"
    with HistoryWriter(db) as w:
        for k in range(1, 251):
            w.append(make_record(k, 0.99 if k != 7 else 0.95))
    url = start_dashboard(graph, {"history": str(db), "history_page": 100})
    end = time.monotonic() + 60
    while "every record read" not in graph.log_text() and time.monotonic() < end:
        time.sleep(0.2)
    assert "history " + str(db) + ": 250 records (the newest 100 read; the older ones follow in the background)" \
        in graph.log_text()
    assert "every record read (150 older ones in" in graph.log_text(), graph.log_text()
    with urllib.request.urlopen(url + "api/snapshot", timeout=30) as r:
        (bridge,) = json.loads(r.read())["bridges"]
    assert bridge["trend"]["records"] == 250 and bridge["latest"]["sequence"] == 250
    assert bridge["trend"]["sequence"] == list(range(1, 251)) and min(bridge["trend"]["mac"]) == 0.95
