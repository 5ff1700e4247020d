"""The dashboard's web server (aiohttp, no rclpy): the page, its static files, a JSON snapshot and a
WebSocket of live events. Read-only: GET (and HEAD) only, nothing changes any state.

The server runs its own asyncio loop in a thread; ``push(event)`` may be called from any thread (the
ROS callbacks). With a ``token``, every request needs ``?token=...``, ``Authorization: Bearer ...`` or the
cookie the page is served with; without it the answer is 401 and the refusal is logged.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import threading
import time
from collections.abc import Callable
from pathlib import Path

from aiohttp import WSMsgType, web

from bridge_monitor.dashboard.state import MAX_RECORDS_PAGE
from bridge_monitor.errors import BridgeMonitorError

STATIC = Path(__file__).with_name("static")
#: The only files served under /static/ (the page and the vendored uPlot).
STATIC_FILES = {"dashboard.js": "text/javascript", "dashboard.css": "text/css",
                "uPlot.iife.min.js": "text/javascript", "uPlot.min.css": "text/css", "uPlot.LICENSE": "text/plain"}
#: Seconds between node-health pushes (so a node going quiet shows as stale without new messages).
HEALTH_PERIOD = 1.0


#: The cookie the page gets with its token, so that its files and its WebSocket carry the token too.
COOKIE = "bridge_monitor_token"


def _given_token(request: web.Request) -> str:
    auth = request.headers.get("Authorization", "")
    if auth.startswith("Bearer "):
        return auth[len("Bearer "):].strip()
    return request.query.get("token", "") or request.cookies.get(COOKIE, "")


class LoopServer:
    """An aiohttp server in an asyncio loop of its own thread: ``start()`` binds (``_bind``, in the loop) and
    serves; ``stop()`` closes it (``_close``) and ends the thread; ``call(fn, *args)`` runs ``fn`` in the loop
    from any thread."""

    name = "server"

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self.loop = asyncio.new_event_loop()
        self._runner: web.AppRunner | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> int:
        """Bind and serve in a thread; returns the bound port. OSError when the address is taken."""
        self.loop.run_until_complete(self._bind())
        self._thread = threading.Thread(target=self.loop.run_forever, name=self.name, daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        if self._thread is None:
            return
        asyncio.run_coroutine_threadsafe(self._close(), self.loop).result(5)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(5)
        self._thread = None

    def call(self, fn: Callable, *args) -> None:
        """Run ``fn(*args)`` in the server's loop (thread-safe)."""
        self.loop.call_soon_threadsafe(fn, *args)

    async def _serve(self, app: web.Application) -> None:
        """Serve ``app`` on host:port; ``self.port`` becomes the bound one (when port was 0)."""
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        await web.TCPSite(self._runner, self.host, self.port).start()
        self.port = self._runner.addresses[0][1]

    async def _bind(self) -> None:
        raise NotImplementedError

    async def _close(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()


class WebServer(LoopServer):
    """``snapshot()``, ``health()`` and ``bridge_view(id)`` (BridgeMonitorError: 404) return the state as dicts
    (called in the server's thread, so they must lock what they read); ``log(text)`` reports refusals and
    errors."""

    def __init__(self, snapshot: Callable[[], dict], health: Callable[[], dict], host: str, port: int,
                 token: str = "", log: Callable[[str], None] = print,
                 bridge_view: Callable[[str], dict] | None = None,
                 records_page: Callable[[str, str, int], dict] | None = None):
        super().__init__(host, port)
        self.snapshot, self.health, self.log = snapshot, health, log
        self.token = token
        self.bridge_view = bridge_view
        self.records_page = records_page  # (bridge id, cursor text, limit) -> a page; blocking: run in a thread
        self.clients: set[web.WebSocketResponse] = set()

    name = "dashboard-web"

    def push(self, event: dict) -> None:
        """Send an event to every open page (thread-safe)."""
        text = json.dumps(event, allow_nan=False)
        self.call(self._send_all, text)

    # -- inside the loop -------------------------------------------------------------------------------

    async def _bind(self) -> None:
        app = web.Application(middlewares=[self._auth])
        app.router.add_get("/", self._index)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/api/snapshot", self._snapshot)
        app.router.add_get("/api/bridge/{bridge_id}", self._bridge)
        app.router.add_get("/api/records/{bridge_id}", self._records)
        app.router.add_get("/ws", self._websocket)
        await self._serve(app)
        self.loop.create_task(self._health_loop())

    async def _close(self) -> None:
        for ws in list(self.clients):
            await ws.close()
        await super()._close()

    @web.middleware
    async def _auth(self, request: web.Request, handler):
        if self.token and not hmac.compare_digest(_given_token(request).encode(), self.token.encode()):
            self.log(f"refused {request.method} {request.path} from {request.remote}: no valid token (401)")
            return web.Response(status=401, text="401: this dashboard needs its token (?token=...)\n",
                                headers={"WWW-Authenticate": "Bearer"})
        return await handler(request)

    async def _index(self, request: web.Request) -> web.StreamResponse:
        page = web.FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})
        if self.token:
            page.set_cookie(COOKIE, self.token, httponly=True, samesite="Strict", path="/")
        return page

    async def _static(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        if name not in STATIC_FILES:
            raise web.HTTPNotFound()
        return web.FileResponse(STATIC / name, headers={"Content-Type": STATIC_FILES[name]})

    async def _snapshot(self, request: web.Request) -> web.Response:
        return web.json_response(self.snapshot(), dumps=lambda d: json.dumps(d, allow_nan=False))

    async def _bridge(self, request: web.Request) -> web.Response:
        """One bridge's view; 404 with the one line of a bridge that is not on the route (nor in any record)."""
        if self.bridge_view is None:
            raise web.HTTPNotFound()
        try:
            view = self.bridge_view(request.match_info["bridge_id"])
        except BridgeMonitorError as exc:
            return web.Response(status=404, text=f"404: {exc}\n")
        return web.json_response(view, dumps=lambda d: json.dumps(d, allow_nan=False))

    async def _records(self, request: web.Request) -> web.Response:
        """A page of a bridge's stored records, read from the history on demand (``?before=CURSOR&limit=N``);
        404 without a history, 400 with one line for a bad cursor or limit."""
        if self.records_page is None:
            return web.Response(status=404, text="404: this dashboard reads no history\n")
        limit = request.query.get("limit", "50")
        if not (limit.isdigit() and 1 <= int(limit) <= MAX_RECORDS_PAGE):
            return web.Response(status=400, text=f"400: limit must be 1..{MAX_RECORDS_PAGE}\n")
        try:
            page = await self.loop.run_in_executor(None, self.records_page, request.match_info["bridge_id"],
                                                   request.query.get("before", ""), int(limit))
        except BridgeMonitorError as exc:
            return web.Response(status=400, text=f"400: {exc}\n")
        return web.json_response(page, dumps=lambda d: json.dumps(d, allow_nan=False))

    async def _websocket(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=20.0)
        await ws.prepare(request)
        await ws.send_str(json.dumps(self.snapshot(), allow_nan=False))
        self.clients.add(ws)
        try:
            async for msg in ws:  # the page sends nothing that changes anything; read only to see it close
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            self.clients.discard(ws)
        return ws

    def _send_all(self, text: str) -> None:
        for ws in list(self.clients):
            if not ws.closed:
                self.loop.create_task(self._send(ws, text))

    async def _send(self, ws: web.WebSocketResponse, text: str) -> None:
        try:
            await ws.send_str(text)
        except (ConnectionError, RuntimeError):  # the page went away meanwhile
            self.clients.discard(ws)

    async def _health_loop(self) -> None:
        while True:
            await asyncio.sleep(HEALTH_PERIOD)
            if self.clients:
                self._send_all(json.dumps(self.health() | {"wall_time": time.time()}, allow_nan=False))
