"""The dashboard's web server: static page, a WebSocket of decimated updates, commands.

Routes::

    GET  /              the page (static/index.html)
    GET  /static/...    its script and style (bundled: the top-side is offline at sea)
    GET  /api/config    display settings, the skin geometry, whether commands need a login
    GET  /api/state     the current values per vehicle and finger (JSON, see view.py)
    POST /api/command   {"vehicle", "finger", "command": "tare"} -> the gateway's answer
    POST /api/login     {"token"} -> a session cookie (when commands need the token)
    GET  /ws            WebSocket: {"type": "hello"} then {"type": "batch", "items": [...]}

Who may do what is :mod:`.access`: every request's ``Host`` must be one of the
dashboard's names, the WebSocket and every POST must come from the dashboard's own page
(``Origin``), commands are listed, rate-limited, and need the operator token beyond
loopback. Every JSON written is strict (the hub takes only finite numbers).

Every ``1/rate_hz`` s the hub is drained into one batch sent to every page, and at once
(at most every ``MIN_FLUSH_S``) when a wrench's flags or contact state change, so an
alarm does not wait for the display clock. Building a batch or a state runs in a worker
thread, never on the event loop. A page that cannot keep up loses whole batches,
counted and shown to it (``lagged``); one whose socket takes no batch for
``client_timeout_s`` is cut (``clients_dropped``); at most ``max_clients`` pages at once
(``clients_refused``); an HTTP connection that sends no complete request within
``client_timeout_s`` is closed.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import socket
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web
from seaskin_gateway.core.types import SkinGeometry

from .access import (
    COOKIE,
    FINGER_BURST,
    FINGER_RATE,
    LOGIN_RATE,
    SESSION_S,
    TOTAL_BURST,
    TOTAL_RATE,
    AccessPolicy,
    RateLimiter,
    Sessions,
)
from .bridge import CommandResult
from .checks import strict_dumps, strict_loads
from .hub import Hub, Message
from .view import build_view

log = logging.getLogger(__name__)

STATIC_DIR = Path(str(resources.files("seaskin_host.topside") / "static"))
MIN_FLUSH_S = 0.005
STATE_CACHE_S = 0.1  # /api/state's views are rebuilt at most this often
MAX_BODY_BYTES = 4096  # a command or a login
MAX_COMMANDS_IN_FLIGHT = 4  # each may wait 3 s for its gateway
MAX_CLIENT_BUFFER = 65536  # bytes written to a page's socket and not yet taken
# the kernel's send buffer of a page's socket (Linux doubles it); fixed, not autotuned up to
# tcp_wmem's 4 MB: a stalled page then holds at most this much kernel memory, and is seen
# as stalled once it holds it, however little the pages are sent
CLIENT_SNDBUF = 65536

Commander = Callable[[str, str | None, str], CommandResult]
Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


@dataclass(frozen=True)
class DisplayOptions:
    rate_hz: float = 30.0  # updates per second per finger sent to the page
    stale_after_s: float = 1.0  # a finger with no wrench for this long is stale
    window_s: float = 10.0  # plot history

    def to_json(self) -> dict[str, float]:
        return {"rate_hz": self.rate_hz, "stale_after_s": self.stale_after_s,
                "window_s": self.window_s}


@dataclass(frozen=True)
class ServerLimits:
    max_clients: int = 32  # WebSocket pages at once
    client_queue: int = 16  # batches waiting for one page
    client_timeout_s: float = 10.0  # a page's socket taking nothing; an HTTP request


def skin_json(skin: SkinGeometry) -> dict[str, Any]:
    return {"name": skin.name, "taxels": [
        {"name": t.name, "kind": t.kind.value, "position_mm": list(t.position_mm),
         "axis": list(t.axis)} for t in skin.taxels]}


def rss_mb() -> float | None:
    """This process's resident memory, MB (Linux /proc), else None."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return round(pages * os.sysconf("SC_PAGE_SIZE") / 1e6, 1)


def _malloc_trim() -> Callable[[], object] | None:
    try:
        import ctypes

        trim = ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None
    return lambda: trim(0)


_TRIM = _malloc_trim()
TRIM_EVERY_S = 1.0


def release_memory() -> None:
    """Give freed heap back to the system (glibc ``malloc_trim``; elsewhere nothing).
    Without it, memory freed after a flood stays counted in the RSS: the allocator
    keeps it for reuse, fragmented between what is still live."""
    if _TRIM is not None:
        _TRIM()


def batch_json(messages: list[Message], hub: Hub, zenoh: str,
               monitor: dict[str, Any] | None = None,
               expired: list[tuple[str, str | None]] | None = None) -> str:
    out: dict[str, Any] = {"type": "batch", "server_time": time.time(), "zenoh": zenoh,
                           "counters": hub.counters().to_json(),
                           "items": [m.to_json() for m in messages]}
    if monitor is not None:
        out["monitor"] = monitor
    if expired:
        out["expired"] = [{"vehicle": v, "finger": f} for v, f in expired]
    return strict_dumps(out)


def json_response(data: Any, status: int = 200) -> web.Response:
    return web.json_response(data, status=status, dumps=strict_dumps)


def _error(status: int, reason: str) -> web.Response:
    return json_response({"result": "error", "reason": reason}, status)


class _Client:
    """One page: its queue of batches, and its socket's backlog watched against
    ``timeout_s`` (a page whose socket stays full that long is cut: ``on_cut``)."""

    def __init__(self, ws: web.WebSocketResponse, req: web.Request, size: int,
                 timeout_s: float, on_cut: Callable[[], None]) -> None:
        self.ws = ws
        self.transport = req.transport
        self.queue: asyncio.Queue[str] = asyncio.Queue(size)
        self.lagged = 0
        self.timeout_s = timeout_s
        self.on_cut = on_cut
        self._full_since: float | None = None

    def offer(self, text: str) -> None:
        if self.transport is not None and \
                self.transport.get_write_buffer_size() > MAX_CLIENT_BUFFER:
            self.lagged += 1  # its socket is full: queueing more only holds memory
            now = time.monotonic()
            if self._full_since is None:
                self._full_since = now
            elif now - self._full_since > self.timeout_s:
                self.cut()
            return
        self._full_since = None
        try:
            self.queue.put_nowait(text)
        except asyncio.QueueFull:
            self.lagged += 1
            self.queue.get_nowait()
            self.queue.put_nowait(text)

    def cut(self) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.on_cut()
            log.info("a page took nothing for %g s: cut", self.timeout_s)
        self.abort()

    def abort(self) -> None:
        if self.transport is not None:
            self.transport.abort()


class Dashboard:
    """The aiohttp application around one hub."""

    def __init__(self, hub: Hub, commander: Commander, skin: SkinGeometry,
                 options: DisplayOptions = DisplayOptions(),
                 link_state: Callable[[], str] = lambda: "connected",
                 policy: AccessPolicy | None = None,
                 limits: ServerLimits = ServerLimits()) -> None:
        self.hub = hub
        self.link_state = link_state
        self.commander = commander
        self.skin = skin
        self.options = options
        self.policy = policy or AccessPolicy.for_bind("127.0.0.1")[0]
        self.limits = limits
        self.port = 0  # set by serve() once listening
        self.clients: set[_Client] = set()
        self.counts = Counter[str]()
        self._work = ThreadPoolExecutor(2, thread_name_prefix="dashboard-view")
        self._commands = ThreadPoolExecutor(MAX_COMMANDS_IN_FLIGHT,
                                            thread_name_prefix="dashboard-command")
        self._in_flight = 0
        self._finger_rate = RateLimiter(FINGER_RATE, FINGER_BURST)
        self._total_rate = RateLimiter(TOTAL_RATE, TOTAL_BURST)
        self._login_rate = RateLimiter(LOGIN_RATE, 3)
        self._sessions = Sessions()
        self._state_cache: tuple[float, str] = (float("-inf"), "")
        self._state_lock = asyncio.Lock()
        self._broadcaster: asyncio.Task[None] | None = None
        self._freed = False  # something large went (keys expired, a page left): trim
        self._next_trim = 0.0

        @web.middleware
        async def check_host(request: web.Request, handler: Handler) -> web.StreamResponse:
            return await self._check_host(request, handler)

        self.app = web.Application(middlewares=[check_host],
                                   client_max_size=MAX_BODY_BYTES)
        self.app.router.add_get("/", self._index)
        self.app.router.add_get("/api/config", self._config)
        self.app.router.add_get("/api/state", self._state)
        self.app.router.add_post("/api/command", self._command)
        self.app.router.add_post("/api/login", self._login)
        self.app.router.add_get("/ws", self._ws)
        self.app.router.add_static("/static", STATIC_DIR)
        self.app.on_startup.append(self._start)
        self.app.on_shutdown.append(self._shutdown)

    # -- health ----------------------------------------------------------------------------
    def monitor_json(self) -> dict[str, Any]:
        """The monitor's own health: its pages, what it refused, its memory."""
        return {"clients": len(self.clients), **{k: self.counts[k] for k in (
            "clients_refused", "clients_dropped", "hosts_refused", "origins_refused",
            "commands_sent", "commands_refused", "logins_failed")}, "rss_mb": rss_mb()}

    # -- the broadcast loop ----------------------------------------------------------------
    async def _start(self, _app: web.Application) -> None:
        self._broadcaster = asyncio.create_task(self._broadcast_forever())

    async def _shutdown(self, _app: web.Application) -> None:
        if self._broadcaster is not None:
            self._broadcaster.cancel()
            done, _ = await asyncio.wait({self._broadcaster}, timeout=1.0)
            if not done:
                log.warning("the broadcast loop did not end within 1 s of its cancel")
        for c in list(self.clients):  # a stalled page must not hold the shutdown up
            c.abort()
        self._work.shutdown(wait=False, cancel_futures=True)
        self._commands.shutdown(wait=False, cancel_futures=True)

    async def _off_loop(self, fn: Callable[[], Any]) -> Any:
        return await asyncio.get_running_loop().run_in_executor(self._work, fn)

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
                    text = strict_dumps({"type": "link", "zenoh": link})
                    for c in self.clients:
                        c.offer(text)
                # the display's frame clock, or sooner for an alarm
                # asyncio.timeout, not wait_for: 3.11's wait_for swallows a cancel that
                # comes as the wait ends, and this loop then outlives the shutdown
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(period):
                        await wake.wait()
                wake.clear()
                batch = await self._off_loop(self._next_batch)
                if batch is not None:
                    for c in self.clients:
                        c.offer(batch)
                if self._freed and time.monotonic() >= self._next_trim:
                    self._freed = False
                    self._next_trim = time.monotonic() + TRIM_EVERY_S
                    await self._off_loop(release_memory)
                await asyncio.sleep(MIN_FLUSH_S)  # bounds the flush rate if flags flicker
        finally:
            self.hub.on_alarm = None

    def _next_batch(self) -> str | None:
        messages = self.hub.drain()
        expired = self.hub.take_expired()
        if expired:
            self._freed = True
        if not (messages or expired) or not self.clients:
            return None
        return batch_json(messages, self.hub, self.link_state(), self.monitor_json(), expired)

    # -- access ----------------------------------------------------------------------------
    async def _check_host(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        if not self.policy.host_allowed(request.headers.get("Host"), self.port):
            self.counts["hosts_refused"] += 1
            return _error(421, "this dashboard does not answer to that host name "
                               "(--allow-host)")
        return await handler(request)

    def _same_origin(self, req: web.Request) -> bool:
        if self.policy.origin_allowed(req.headers.get("Origin"), self.port):
            return True
        self.counts["origins_refused"] += 1
        return False

    def _operator(self, req: web.Request) -> bool:
        if self.policy.token is None:
            return True
        auth = req.headers.get("Authorization", "")
        if auth.startswith("Bearer ") and self.policy.token_ok(auth[7:]):
            return True
        return self._sessions.valid(req.cookies.get(COOKIE))

    async def _json_body(self, req: web.Request) -> dict[str, Any] | web.Response:
        if req.content_type != "application/json":
            return _error(415, "send application/json")
        try:
            body = strict_loads(await req.read())
        except web.HTTPRequestEntityTooLarge:
            return _error(413, f"at most {MAX_BODY_BYTES} bytes")
        except ValueError as exc:
            return _error(400, f"bad request: {str(exc)[:100]}")
        if not isinstance(body, dict):
            return _error(400, "bad request: not a JSON object")
        return body

    # -- routes ----------------------------------------------------------------------------
    async def _index(self, _req: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC_DIR / "index.html")

    async def _config(self, _req: web.Request) -> web.Response:
        return json_response({"display": self.options.to_json(), "skin": skin_json(self.skin),
                              "commands": sorted(self.policy.commands),
                              "login": self.policy.token is not None})

    def _vehicles_text(self) -> str:
        views = build_view(self.hub.snapshot(), self.hub.now(),
                           stale_after=self.options.stale_after_s)
        return strict_dumps([v.to_json() for v in views])

    async def _state(self, _req: web.Request) -> web.Response:
        async with self._state_lock:  # one build at a time, shared by whoever asks
            at, vehicles = self._state_cache
            if time.monotonic() - at > STATE_CACHE_S:
                vehicles = await self._off_loop(self._vehicles_text)
                self._state_cache = (time.monotonic(), vehicles)
        rest = strict_dumps({"zenoh": self.link_state(),
                             "counters": self.hub.counters().to_json(),
                             "monitor": self.monitor_json()})
        return web.Response(text='{"vehicles":' + vehicles + "," + rest[1:],
                            content_type="application/json")

    async def _login(self, req: web.Request) -> web.Response:
        if not self._same_origin(req):
            return _error(403, "cross-origin request")
        body = await self._json_body(req)
        if isinstance(body, web.Response):
            return body
        if self.policy.token is None:
            return json_response({"result": "applied", "reason": "no login needed"})
        token = body.get("token")
        if not self._login_rate.allow():
            self.counts["logins_failed"] += 1
            return _error(429, f"too many logins: at most {LOGIN_RATE:g} a second")
        if not isinstance(token, str) or not self.policy.token_ok(token):
            self.counts["logins_failed"] += 1
            return _error(401, "wrong operator token")
        resp = json_response({"result": "applied", "reason": ""})
        resp.set_cookie(COOKIE, self._sessions.new(), httponly=True, samesite="Strict",
                        max_age=int(SESSION_S), path="/")
        return resp

    async def _command(self, req: web.Request) -> web.Response:
        refused = self._command_refused(req)
        if refused is not None:
            self.counts["commands_refused"] += 1
            return refused
        body = await self._json_body(req)
        if isinstance(body, web.Response):
            self.counts["commands_refused"] += 1
            return body
        vehicle, finger, command = body.get("vehicle"), body.get("finger"), \
            body.get("command", "tare")
        answer = self._check_command(vehicle, finger, command)
        if answer is not None:
            self.counts["commands_refused"] += 1
            return answer
        assert isinstance(vehicle, str) and isinstance(command, str)
        self._in_flight += 1
        self.counts["commands_sent"] += 1
        try:
            result = await asyncio.get_running_loop().run_in_executor(
                self._commands, self.commander, vehicle, finger, command)
        finally:
            self._in_flight -= 1
        log.info("command %s %s/%s -> %s %s", command, vehicle, finger, result.result,
                 result.reason)
        return json_response(result.to_json())

    def _command_refused(self, req: web.Request) -> web.Response | None:
        if not self._same_origin(req):
            return _error(403, "cross-origin request")
        if not self._operator(req):
            return _error(401, "log in with the operator token first (POST /api/login)")
        return None

    def _check_command(self, vehicle: Any, finger: Any, command: Any) -> web.Response | None:
        if not isinstance(vehicle, str) or not (finger is None or isinstance(finger, str)) \
                or not isinstance(command, str):
            return _error(400, "bad request: vehicle and command are strings, finger a "
                               "string or null")
        if command not in self.policy.commands:
            return _error(403, f"command {command[:32]!r} is not enabled on this dashboard "
                               f"(enabled: {', '.join(sorted(self.policy.commands))}; "
                               "--allow-command)")
        if self.link_state() == "connected" and not self.hub.knows(vehicle, finger):
            return _error(404, "no such vehicle or finger on this dashboard")
        if not self._finger_rate.allow((vehicle, finger)):
            return _error(429, f"at most {FINGER_RATE:g} command a second per finger "
                               f"(burst {FINGER_BURST})")
        if not self._total_rate.allow() or self._in_flight >= MAX_COMMANDS_IN_FLIGHT:
            return _error(429, f"at most {TOTAL_RATE:g} commands a second (burst "
                               f"{TOTAL_BURST}) and {MAX_COMMANDS_IN_FLIGHT} at once")
        return None

    async def _ws(self, req: web.Request) -> web.StreamResponse:
        if not self._same_origin(req):
            return _error(403, "cross-origin WebSocket")
        if len(self.clients) >= self.limits.max_clients:
            self.counts["clients_refused"] += 1
            return _error(503, f"at most {self.limits.max_clients} pages at once")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(req)
        sock = req.transport.get_extra_info("socket") if req.transport else None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, CLIENT_SNDBUF)
        client = _Client(ws, req, self.limits.client_queue, self.limits.client_timeout_s,
                         self._count_cut)
        self.clients.add(client)  # first, so that nothing drained from now on is missed
        sender: asyncio.Task[None] | None = None
        timeout = self.limits.client_timeout_s
        try:
            async with asyncio.timeout(timeout):
                await ws.send_str(strict_dumps({
                    "type": "hello", "display": self.options.to_json(),
                    "skin": skin_json(self.skin), "zenoh": self.link_state()}))
            snapshot = await self._off_loop(self._snapshot_batch)
            if snapshot is not None:  # before the batches queued meanwhile
                async with asyncio.timeout(timeout):
                    await ws.send_str(snapshot)
            sender = asyncio.create_task(self._send_forever(client))
            async for msg in ws:  # the page sends nothing we need; this sees it close
                if msg.type == WSMsgType.ERROR:
                    break
        except ConnectionError:
            log.debug("a page went away")
        except TimeoutError:
            client.cut()
        finally:
            self.clients.discard(client)
            self._freed = True
            if sender is not None:
                sender.cancel()
                with contextlib.suppress(asyncio.CancelledError, ConnectionError):
                    await sender
        return ws

    def _count_cut(self) -> None:
        self.counts["clients_dropped"] += 1

    def _snapshot_batch(self) -> str | None:
        snapshot = self.hub.snapshot()
        return batch_json(snapshot, self.hub, self.link_state(), self.monitor_json()) \
            if snapshot else None

    async def _send_forever(self, client: _Client) -> None:
        sent_lag = 0
        timeout = self.limits.client_timeout_s
        try:
            while True:
                text = await client.queue.get()
                if client.lagged != sent_lag:
                    sent_lag = client.lagged
                    async with asyncio.timeout(timeout):
                        await client.ws.send_str(
                            strict_dumps({"type": "lagged", "batches": sent_lag}))
                async with asyncio.timeout(timeout):
                    await client.ws.send_str(text)
        except TimeoutError:
            client.cut()


async def serve(dashboard: Dashboard, host: str, port: int, stop: asyncio.Event,
                on_ready: Callable[[str], None]) -> None:
    """Serve until ``stop`` is set; ``on_ready(url)`` once listening."""
    timeout = dashboard.limits.client_timeout_s
    runner = web.AppRunner(dashboard.app, access_log=None, shutdown_timeout=2.0,
                           keepalive_timeout=timeout)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    await site.start()
    server = site._server
    sockets = getattr(server, "sockets", None) or []
    dashboard.port = sockets[0].getsockname()[1] if sockets else port
    shown = f"[{host}]" if ":" in host else host
    on_ready(f"http://{shown}:{dashboard.port}/")
    try:
        await stop.wait()
    finally:
        await runner.cleanup()
