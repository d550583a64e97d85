"""The dashboard's web server: static page, a WebSocket of decimated updates, commands.

Routes::

    GET  /              the page (static/index.html)
    GET  /static/...    its script and style (bundled: the top-side is offline at sea)
    GET  /api/config    display settings and the skin geometry (taxel positions, mm)
    GET  /api/state     the current values per vehicle and finger (JSON, see view.py)
    POST /api/command   {"vehicle", "finger", "command": "tare"} -> the gateway's answer
    GET  /ws            WebSocket: {"type": "hello"} then {"type": "batch", "items": [...]}

Every ``1/rate_hz`` s the hub is drained into one batch sent to every page, and at once
(at most every ``MIN_FLUSH_S``) when a wrench's flags or contact state change, so an
alarm does not wait for the display clock; a page that cannot keep up loses whole
batches, counted and shown to it (``lagged``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web
from seaskin_gateway.core.types import SkinGeometry

from .bridge import CommandResult
from .hub import Hub, Message
from .view import build_view

log = logging.getLogger(__name__)

STATIC_DIR = Path(str(resources.files("seaskin_host.topside") / "static"))
CLIENT_QUEUE = 64
MIN_FLUSH_S = 0.005

Commander = Callable[[str, str | None, str], CommandResult]


@dataclass(frozen=True)
class DisplayOptions:
    rate_hz: float = 30.0  # updates per second per finger sent to the page
    stale_after_s: float = 1.0  # a finger with no wrench for this long is stale
    window_s: float = 10.0  # plot history

    def to_json(self) -> dict[str, float]:
        return {"rate_hz": self.rate_hz, "stale_after_s": self.stale_after_s,
                "window_s": self.window_s}


def skin_json(skin: SkinGeometry) -> dict[str, Any]:
    return {"name": skin.name, "taxels": [
        {"name": t.name, "kind": t.kind.value, "position_mm": list(t.position_mm),
         "axis": list(t.axis)} for t in skin.taxels]}


def batch_json(messages: list[Message], hub: Hub, zenoh: str) -> str:
    return json.dumps({"type": "batch", "server_time": time.time(), "zenoh": zenoh,
                       "counters": hub.counters().to_json(),
                       "items": [m.to_json() for m in messages]}, separators=(",", ":"))


class _Client:
    def __init__(self, ws: web.WebSocketResponse) -> None:
        self.ws = ws
        self.queue: asyncio.Queue[str] = asyncio.Queue(CLIENT_QUEUE)
        self.lagged = 0

    def offer(self, text: str) -> None:
        try:
            self.queue.put_nowait(text)
        except asyncio.QueueFull:
            self.lagged += 1
            self.queue.get_nowait()
            self.queue.put_nowait(text)


class Dashboard:
    """The aiohttp application around one hub."""

    def __init__(self, hub: Hub, commander: Commander, skin: SkinGeometry,
                 options: DisplayOptions = DisplayOptions(),
                 link_state: Callable[[], str] = lambda: "connected") -> None:
        self.hub = hub
        self.link_state = link_state
        self.commander = commander
        self.skin = skin
        self.options = options
        self.clients: set[_Client] = set()
        self.app = web.Application()
        self.app.router.add_get("/", self._index)
        self.app.router.add_get("/api/config", self._config)
        self.app.router.add_get("/api/state", self._state)
        self.app.router.add_post("/api/command", self._command)
        self.app.router.add_get("/ws", self._ws)
        self.app.router.add_static("/static", STATIC_DIR)
        self.app.cleanup_ctx.append(self._ticker)

    async def _ticker(self, _app: web.Application) -> Any:
        task = asyncio.create_task(self._broadcast_forever())
        yield
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        for c in list(self.clients):
            await c.ws.close()

    async def _broadcast_forever(self) -> None:
        period = 1.0 / self.options.rate_hz
        loop = asyncio.get_running_loop()
        wake = asyncio.Event()

        def on_alarm() -> None:
            loop.call_soon_threadsafe(wake.set)

        self.hub.on_alarm = on_alarm
        link = self.link_state()
        try:
            while True:
                if self.link_state() != link:  # tell the pages (no batch may be coming)
                    link = self.link_state()
                    text = json.dumps({"type": "link", "zenoh": link})
                    for c in self.clients:
                        c.offer(text)
                # the display's frame clock, or sooner for an alarm
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(wake.wait(), period)
                wake.clear()
                self._flush()
                await asyncio.sleep(MIN_FLUSH_S)  # bounds the flush rate if flags flicker
        finally:
            self.hub.on_alarm = None

    def _flush(self) -> None:
        messages = self.hub.drain()
        if messages and self.clients:
            text = batch_json(messages, self.hub, self.link_state())
            for c in self.clients:
                c.offer(text)

    async def _index(self, _req: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC_DIR / "index.html")

    async def _config(self, _req: web.Request) -> web.Response:
        return web.json_response({"display": self.options.to_json(),
                                  "skin": skin_json(self.skin)})

    async def _state(self, _req: web.Request) -> web.Response:
        views = build_view(self.hub.snapshot(), self.hub.now(),
                           stale_after=self.options.stale_after_s)
        return web.json_response({"vehicles": [v.to_json() for v in views],
                                  "zenoh": self.link_state(),
                                  "counters": self.hub.counters().to_json()})

    async def _command(self, req: web.Request) -> web.Response:
        # Only this page may send commands: a JSON body (a cross-site form cannot send
        # one without a CORS preflight, which is never granted) from our own origin.
        origin = req.headers.get("Origin")
        if origin is not None and origin.split("://", 1)[-1] != req.host:
            return web.json_response({"result": "error", "reason": "cross-origin request"},
                                     status=403)
        if req.content_type != "application/json":
            return web.json_response({"result": "error", "reason": "send application/json"},
                                     status=415)
        try:
            body = await req.json()
            vehicle = str(body["vehicle"])
            finger = None if body.get("finger") is None else str(body["finger"])
            command = str(body.get("command", "tare"))
        except (ValueError, KeyError, TypeError) as exc:
            return web.json_response({"result": "error", "reason": f"bad request: {exc}"},
                                     status=400)
        loop = asyncio.get_running_loop()
        result = await loop.run_in_executor(None, self.commander, vehicle, finger, command)
        log.info("command %s %s/%s -> %s %s", command, vehicle, finger, result.result,
                 result.reason)
        return web.json_response(result.to_json())

    async def _ws(self, req: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(req)
        client = _Client(ws)
        self.clients.add(client)  # first, so that nothing drained from now on is missed
        sender: asyncio.Task[None] | None = None
        try:
            await ws.send_str(json.dumps({"type": "hello", "display": self.options.to_json(),
                                          "skin": skin_json(self.skin),
                                          "zenoh": self.link_state()}))
            snapshot = self.hub.snapshot()
            if snapshot:
                await ws.send_str(batch_json(snapshot, self.hub, self.link_state()))
            sender = asyncio.create_task(self._send_forever(client))
            async for msg in ws:  # the page sends nothing we need; this sees it close
                if msg.type == WSMsgType.ERROR:
                    break
        except ConnectionError:
            log.debug("a page went away")
        finally:
            self.clients.discard(client)
            if sender is not None:
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError, ConnectionError):
                    await sender
        return ws

    async def _send_forever(self, client: _Client) -> None:
        sent_lag = 0
        while True:
            text = await client.queue.get()
            if client.lagged != sent_lag:
                sent_lag = client.lagged
                await client.ws.send_str(json.dumps({"type": "lagged", "batches": sent_lag}))
            await client.ws.send_str(text)


async def serve(dashboard: Dashboard, host: str, port: int, stop: asyncio.Event,
                on_ready: Callable[[str], None]) -> None:
    """Serve until ``stop`` is set; ``on_ready(url)`` once listening."""
    runner = web.AppRunner(dashboard.app, access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    await site.start()
    server = site._server
    sockets = getattr(server, "sockets", None) or []
    actual = sockets[0].getsockname()[1] if sockets else port
    on_ready(f"http://{host}:{actual}/")
    try:
        await stop.wait()
    finally:
        await runner.cleanup()
