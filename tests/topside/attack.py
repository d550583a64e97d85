"""Clients as an attacker (or a strict browser) would use them: raw HTTP with any Host and
Origin headers, WebSocket handshakes with any Origin, a reader of the WebSocket that
takes only strict JSON (as a browser's ``JSON.parse`` does), and a process's RSS."""

from __future__ import annotations

import asyncio
import base64
import http.client
import json
import os
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

from seaskin_host.topside.checks import strict_loads

from .hostile import VALIDATORS


def host_port(url: str) -> tuple[str, int]:
    u = urlsplit(url)
    assert u.hostname is not None and u.port is not None
    return u.hostname, u.port


def origin(url: str) -> str:
    return url.rstrip("/")


def request(url: str, method: str, path: str, headers: dict[str, str] | None = None,
            body: bytes | None = None) -> tuple[int, Any, http.client.HTTPResponse]:
    """(status, the JSON answer, the response); ``headers`` may set Host. The answer
    is the raw bytes if it is not strict JSON."""
    host, port = host_port(url)
    conn = http.client.HTTPConnection(host, port, timeout=10)
    try:
        conn.putrequest(method, path, skip_host="Host" in (headers or {}),
                        skip_accept_encoding=True)
        for k, v in (headers or {}).items():
            conn.putheader(k, v)
        if body is not None:
            conn.putheader("Content-Length", str(len(body)))
        conn.endheaders(body)
        resp = conn.getresponse()
        data = resp.read()
    finally:
        conn.close()
    try:  # strictly, as a browser: a NaN makes the answer unreadable
        answer = strict_loads(data, max_brackets=None) if data else None
    except ValueError:
        answer = data
    return resp.status, answer, resp


def command(url: str, body: dict[str, Any] | bytes, **headers: str) -> tuple[int, Any]:
    raw = body if isinstance(body, bytes) else json.dumps(body).encode()
    h = {"Content-Type": "application/json", "Origin": origin(url)}
    h.update({k.replace("_", "-"): v for k, v in headers.items()})
    h = {k: v for k, v in h.items() if v != ""}
    status, answer, _ = request(url, "POST", "/api/command", h, raw)
    return status, answer


def ws_handshake(url: str, headers: dict[str, str],
                 rcvbuf: int | None = None) -> tuple[int, socket.socket]:
    """A raw WebSocket upgrade with exactly these headers; (status, the open socket).
    ``rcvbuf``: a small receive buffer, for a client that will never read."""
    host, port = host_port(url)
    sock = socket.socket()
    if rcvbuf is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sock.settimeout(10)
    sock.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    headers = {"Host": f"{host}:{port}", **headers}
    lines = ["GET /ws HTTP/1.1", "Upgrade: websocket", "Connection: Upgrade",
             f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13",
             *(f"{k}: {v}" for k, v in headers.items())]
    sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = sock.recv(1)  # byte by byte: nothing past the headers is consumed
        if not chunk:
            break
        head += chunk
    status = int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/1.1 ") else 0
    return status, sock


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


class StrictReader:
    """Reads the dashboard's WebSocket in a thread as a strict page would: every message
    must be strict JSON, every item valid against its topic's schema; counts wrenches."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.messages = 0
        self.not_strict: list[str] = []
        self.invalid: list[Any] = []
        self.wrenches = Counter[tuple[str, str]]()
        self.latest: dict[tuple[str, str], dict[str, Any]] = {}
        self.batch: dict[str, Any] = {}
        self.hello = threading.Event()
        self._stop: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._lock = threading.Lock()

    async def _run(self) -> None:
        import aiohttp

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with aiohttp.ClientSession() as s, s.ws_connect(
                self.url + "ws", headers={"Origin": origin(self.url)}) as ws:
            reader = asyncio.create_task(self._read(ws))
            await self._stop.wait()
            reader.cancel()

    async def _read(self, ws: Any) -> None:
        async for msg in ws:
            self._take(msg.data)

    def _take(self, text: str) -> None:
        with self._lock:
            self.messages += 1
            try:
                msg = strict_loads(text, max_brackets=None)
            except ValueError as exc:
                self.not_strict.append(f"{exc}: {text[:200]}")
                return
            if msg.get("type") == "hello":
                self.hello.set()
            if msg.get("type") != "batch":
                return
            self.batch = msg
            for item in msg["items"]:
                if not VALIDATORS[item["topic"]].is_valid(item["data"]):
                    self.invalid.append(item)
                if item["topic"] == "wrench":
                    k = (item["vehicle"], item["finger"])
                    self.wrenches[k] += 1
                    self.latest[k] = item["data"]

    def wait(self, test: Callable[[StrictReader], bool], timeout: float) -> bool:
        """Until ``test(self)`` holds (checked as batches arrive, every 50 ms)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if test(self):
                    return True
            time.sleep(0.05)  # batches arrive at 30 Hz; nothing finer to await here
        return False

    def __enter__(self) -> StrictReader:
        self._thread.start()
        assert self.hello.wait(15), "no hello on the WebSocket"
        return self

    def __exit__(self, *_: object) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(10)
