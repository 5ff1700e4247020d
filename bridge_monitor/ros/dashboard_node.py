"""dashboard node: a web page of the graph's results (docs/dashboard.md).

Thin shell: subscribes to ``bridge_monitor/assessment``, ``bridge_monitor/alarm`` and ``/diagnostics``,
reads the history store (read-only) for the passes before it started, keeps everything in
``bridge_monitor.dashboard.state`` and serves it with ``bridge_monitor.dashboard.web`` (aiohttp in a
thread of its own). Read-only: no endpoint changes anything; ``token`` guards every request.
"""

from __future__ import annotations

import ipaddress
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from bridge_monitor import safe_input
from bridge_monitor.dashboard.state import DashboardState, clean, split_status_name
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.msgs import alarm_message, record_message
from bridge_monitor.records import signing
from bridge_monitor.records.record import DEFAULT_BRIDGE_ID
from bridge_monitor.ros import params as P
from bridge_monitor.ros.diagnostics import OK, Diagnostics, level_of, values_of
from bridge_monitor.ros.qos import diagnostics_qos, result_qos
from bridge_monitor.ros.runtime import run_main
from bridge_monitor.ros.watch import level_of_error


def _host(value: str) -> str | None:
    try:
        ipaddress.ip_address(value)
    except ValueError:
        return None if value == "localhost" else f"host must be an IP address or localhost, got {value!r}"
    return None


def _history(path: str) -> str | None:
    """Empty, a PostgreSQL URL (checked by ``location.check_location``), or a regular or missing file."""
    from bridge_monitor.history.location import check_location, is_url

    if is_url(path):
        return check_location(path)
    if not path or safe_input.path_kind(path) in ("file", "missing"):
        return None
    return f"history {path}: not a regular file"


def _bind_error(exc: OSError) -> str:
    """Why a port could not be bound, without the address asyncio repeats before the reason."""
    return str(exc.strerror or exc).rsplit(": ", 1)[-1]


def _route(path: str) -> str | None:
    """Empty, or a route file that loads (``route.load_route``: its one line when not)."""
    from bridge_monitor.route import load_route

    try:
        if path:
            load_route(path)
    except BridgeMonitorError as exc:
        return str(exc)
    return None


def _token(value: str) -> str | None:
    if value == "" or (value.isprintable() and " " not in value):
        return None
    return "token must be printable without spaces"


def verify_keys_spec() -> P.Spec:
    return P.Spec("verify_keys", Parameter.Type.STRING_ARRAY, "key files to verify the assessment records with "
                  "(several: chosen by key id); set: only records that verify are shown as results, the others "
                  "as refused (unsigned / FORGED); unset: every record, marked signed or unsigned (docs/security.md)",
                  read_only=True, check=P.key_file_check("verify_keys"))


SPECS = [
    P.Spec("host", "127.0.0.1", "address the web page is served on (0.0.0.0: every interface)",
           read_only=True, check=_host),
    P.Spec("port", 8080, "TCP port of the web page (0: any free one, logged)", 0, 65535, read_only=True),
    P.Spec("token", "", "access token required on every request and the WebSocket (?token= or "
           "Authorization: Bearer); empty: none", read_only=True, check=_token),
    P.Spec("history", "", "history database to read the passes before the start from, read-only: an SQLite file "
           "or a PostgreSQL URL (postgresql://user@host:port/db); empty: none; a missing or empty file and an empty "
           "database are waited for (read once a writer has created the tables)",
           read_only=True, check=_history),
    P.Spec("history_page", 2000, "records read from the history before the page is served (the newest; one bounded "
           "query); the older ones follow in pages of this size in the background", 100, 100000, read_only=True),
    P.Spec("route", "", "route file (YAML, docs/vehicles.md): the first page lists its bridges by name, in its order, "
           "also those without passes yet; empty: the bridges the records name", read_only=True, check=_route),
    P.Spec("foxglove", False, "also run a Foxglove WebSocket server (foxglove-sdk) with the results as channels "
           "(it has no access token: not with token)", read_only=True),
    P.Spec("foxglove_port", 8765, "TCP port of the Foxglove server on host (0: any free one, logged)", 0, 65535,
           read_only=True),
    P.Spec("foxglove_v1_port", 8766, "TCP port on host of the Foxglove server of the older subprotocol "
           "foxglove.websocket.v1 (Foxglove's client library, Lichtblick), beside the SDK's (0: any free one, logged)",
           0, 65535, read_only=True),
    P.Spec("trend_points", 2000, "MAC trend points sent per bridge; a longer history is decimated "
           "(minimum and maximum per bucket)", 10, 100000, read_only=True),
    P.Spec("stale_after", 5.0, "a node silent on /diagnostics for longer than this is shown stale [s]",
           0.5, 3600.0, read_only=True),
    verify_keys_spec(),
]

TOPICS = """  sub bridge_monitor/assessment (sensor_msgs/JointState): the assessment record of every pass
  sub bridge_monitor/alarm (diagnostic_msgs/DiagnosticArray): each bridge's multi-pass alarm
  sub /diagnostics (diagnostic_msgs/DiagnosticArray): node health, the passes the sync node dropped
  pub /diagnostics (diagnostic_msgs/DiagnosticArray)
  serves http://HOST:PORT/ (the route's bridges; #bridge=ID one bridge's view), /ws (WebSocket of live events),
  /api/snapshot (JSON), /api/bridge/ID (one bridge, JSON; 404 with one line for a bridge not on the route),
  /api/records/ID?before=CURSOR&limit=N (a page of its stored records, newest first, read on demand)
  with foxglove: ws://HOST:FOXGLOVE_PORT (foxglove.sdk.v1) and ws://HOST:FOXGLOVE_V1_PORT (foxglove.websocket.v1),
  channels /bridge_monitor/mac, /bridge_monitor/assessment, /bridge_monitor/alarm, /diagnostics (JSON)"""


class DashboardNode(Node):
    def __init__(self):
        super().__init__("dashboard")
        self.values = v = P.declare(self, SPECS)
        P.guard(self, SPECS)  # every parameter is read-only; use_sim_time is fixed too
        if v["foxglove"] and v["token"]:
            raise P.StartupError("foxglove: the Foxglove server has no access control; leave token empty or "
                                 "foxglove off")
        from bridge_monitor.route import load_route

        self.state = DashboardState(v["trend_points"], v["stale_after"], signing.Keyring.load(v["verify_keys"] or []),
                                    load_route(v["route"]) if v["route"] else None)
        self.lock = threading.Lock()
        self.ns = "/" + self.get_namespace().strip("/")
        self.diag = Diagnostics(self)
        self._history_loaded = False
        self._waiting_for_writer = False  # the history is empty so far (logged once)
        self._rest: tuple[int, int] | None = None  # cursor of the history's next page (None: all read)
        self._stopping = threading.Event()
        self._pager: threading.Thread | None = None
        self._load_history()
        from bridge_monitor.dashboard.web import WebServer  # aiohttp only where the dashboard runs

        self.web = WebServer(self._snapshot, self._health, v["host"], v["port"], v["token"],
                             self.get_logger().warning, self._bridge_view,
                             self._records_page if v["history"] else None)
        try:
            port = self.web.start()
        except OSError as exc:
            raise P.StartupError(f"cannot serve on {v['host']}:{v['port']}: {_bind_error(exc)}") from None
        self.url = f"http://{v['host']}:{port}/"
        self._page_rest()
        self.fox = self._start_foxglove()
        q = result_qos(reader=True)  # every record and alarm change, also while the page is being served
        self.create_subscription(JointState, record_message.TOPIC, self._on_record, q, raw=True)
        self.create_subscription(DiagnosticArray, alarm_message.TOPIC, self._on_alarm, q, raw=True)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, diagnostics_qos())
        self.create_timer(2.0, self._report, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"dashboard at {self.url}" + (" (token required)" if v["token"] else ""))

    def _start_foxglove(self):
        """The Foxglove server (None when off)."""
        v = self.values
        if not v["foxglove"]:
            return None
        from bridge_monitor.dashboard.foxglove_bridge import FoxgloveBridge

        try:
            fox = FoxgloveBridge(v["host"], v["foxglove_port"], v["foxglove_v1_port"])
        except OSError as exc:  # the foxglove.websocket.v1 server's port
            raise P.StartupError(f"foxglove: cannot serve foxglove.websocket.v1 on {v['host']}:"
                                 f"{v['foxglove_v1_port']}: {_bind_error(exc)}") from None
        except Exception as exc:  # the SDK raises its own error types (a taken port, ...)
            raise P.StartupError(f"foxglove: cannot serve on {v['host']}:{v['foxglove_port']}: {exc}") from None
        self.get_logger().info(f"foxglove at ws://{v['host']}:{fox.port}")
        self.get_logger().info(f"foxglove (foxglove.websocket.v1) at ws://{v['host']}:{fox.v1_port}")
        return fox

    def destroy_node(self):
        pager = getattr(self, "_pager", None)
        if pager is not None:
            self._stopping.set()
            pager.join(10)
        if getattr(self, "fox", None) is not None:
            self.fox.stop()
        if getattr(self, "web", None) is not None:
            self.web.stop()
        return super().destroy_node()

    def _load_history(self) -> None:
        """The newest page of the passes stored (once the file exists) and every stored alarm change; the older
        pages are read by ``_page_rest`` once the page is served."""
        from bridge_monitor.history.location import is_url, open_reader, redact
        from bridge_monitor.history.store import NotWrittenYet

        path = self.values["history"]
        if not path or self._history_loaded or (not is_url(path) and safe_input.path_kind(path) == "missing"):
            return
        try:
            with open_reader(path) as db:
                records, self._rest = db.records_page(self.values["history_page"])
                alarms, total = db.alarms(), db.count()
        except NotWrittenYet as exc:  # started before the first writer: read it once one has (``_report``)
            if not self._waiting_for_writer:
                self._waiting_for_writer = True
                self.get_logger().info(f"{exc}; read once a writer has created them")
            return
        except BridgeMonitorError as exc:
            raise P.StartupError(str(exc)) from None
        with self.lock:
            for r in records:
                self.state.add_record(r)
            self.state.add_stored_alarms(alarms)
        self._history_loaded = True
        rest = f" (the newest {len(records)} read; the older ones follow in the background)" if self._rest else ""
        self.get_logger().info(f"history {redact(path)}: {total} records{rest}")

    def _page_rest(self) -> None:
        """Read the history's older pages in a thread of their own (when there are any and it is not running)."""
        if self._rest is not None and self._pager is None:
            self._pager = threading.Thread(target=self._read_pages, args=(self._rest,), name="history-pages",
                                           daemon=True)
            self._pager.start()

    def _read_pages(self, cursor) -> None:
        """Page by page, each a bounded query, into the state; the open pages get a new snapshot at most once a
        second and at the end."""
        from bridge_monitor.history.location import open_reader, redact

        path, start, read, pushed = self.values["history"], time.monotonic(), 0, time.monotonic()
        try:
            with open_reader(path) as db:
                while cursor is not None and not self._stopping.is_set():
                    records, cursor = db.records_page(self.values["history_page"], cursor)
                    with self.lock:
                        for r in records:
                            self.state.add_record(r)
                    read += len(records)
                    if cursor is None or time.monotonic() - pushed > 1.0:
                        self.web.push(self._snapshot())
                        pushed = time.monotonic()
        except BridgeMonitorError as exc:
            self.get_logger().error(f"{exc} (after {read} older records)")
            return
        if cursor is None:
            self.get_logger().info(f"history {redact(path)}: every record read ({read} older ones in "
                                   f"{time.monotonic() - start:.1f} s)")

    def _snapshot(self) -> dict:
        with self.lock:
            return self.state.snapshot(time.monotonic())

    def _bridge_view(self, bridge_id: str) -> dict:
        with self.lock:
            return self.state.bridge_view(bridge_id)

    def _records_page(self, bridge_id: str, before: str, limit: int) -> dict:
        """A page of a bridge's stored records from the history, on demand (the web server's thread pool)."""
        from bridge_monitor.dashboard.state import read_page

        records, cursor = read_page(self.values["history"], bridge_id, before, limit)
        with self.lock:
            return self.state.records_page(bridge_id, records, cursor)

    def _health(self) -> dict:
        with self.lock:
            return self.state.health(time.monotonic())

    def _push(self, event) -> None:
        if event is not None:
            self.web.push(event)

    def _on_message(self, raw: bytes, decode, what: str, apply, forward) -> None:
        """Decode a raw message (a bad one is one log line), apply it to the state, push the event, and
        forward it to Foxglove when that is on."""
        try:
            value = decode(raw)
        except BridgeMonitorError as exc:
            self.get_logger().error(f"bad {what} message: {exc}")
            return
        with self.lock:
            event = apply(value)
        self._push(event)
        if self.fox is not None:
            forward(self.fox, value)

    def _on_record(self, raw: bytes) -> None:
        self._on_message(raw, record_message.from_cdr, "assessment", self.state.add_record,
                         lambda fox, rec: fox.record(rec) if self.state.admits(rec) else None)

    def _on_alarm(self, raw: bytes) -> None:
        """Alarm states; with ``verify_keys`` only signed ones count (DashboardState.receive_alarms)."""
        try:
            alarms = alarm_message.from_cdr(raw)
        except BridgeMonitorError as exc:
            self.get_logger().error(f"bad alarm message: {exc}")
            return
        with self.lock:
            events, kept = self.state.receive_alarms(alarms)
        for event in events:
            if event["type"] == "refused":
                self.get_logger().warning(f"bridge {event['bridge_id']}: {event['refused']['reason']}",
                                          throttle_duration_sec=5.0)
            self._push(event)
        if self.fox is not None and kept:
            self.fox.alarms(kept)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for st in msg.status:
            ns, node, task = split_status_name(st.name)
            if ns != self.ns or node == "dashboard":
                continue
            vals = values_of(st)
            with self.lock:
                self.state.heard(f"{node}: {task}", level_of(st), st.message, now)
                drop = (self.state.add_drop(self._drop_bridge(), node, vals["sequence"], vals["reason"],
                                            vals.get("run_id", ""))
                        if node == "sync" and task == "pass" and level_of(st) == level_of_error() and "reason" in vals
                        and "sequence" in vals else None)
            self._push(drop)
        if self.fox is not None:
            self.fox.diagnostics([{"name": clean(st.name), "level": level_of(st), "message": clean(st.message)}
                                  for st in msg.status])

    def _drop_bridge(self) -> str:
        """The bridge a dropped pass belongs to: the sync node names none, so the only one known (else the default)."""
        known = list(self.state.bridges)
        return known[0] if len(known) == 1 else DEFAULT_BRIDGE_ID

    def _report(self) -> None:
        if not self._history_loaded:
            try:
                self._load_history()
                self._page_rest()
            except BridgeMonitorError as exc:
                self.get_logger().error(str(exc))
        clients = len(self.web.clients)
        self.diag.publish([self.diag.status("web", OK, f"serving {self.url}", {"url": self.url, "clients": clients})])


HELP = P.usage("dashboard", "Serve a read-only web page of the MAC trend, shapes, alarms and node health.",
               SPECS, TOPICS)


def main(argv: list[str] | None = None) -> int:
    return run_main("dashboard", DashboardNode, HELP, argv)


if __name__ == "__main__":
    sys.exit(main())
