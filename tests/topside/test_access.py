"""The dashboard's HTTP and WebSocket side, attacked as a web page or a local process
would: forged Host and Origin headers (DNS rebinding), commands that are not the
page's, floods of tares, foreign WebSocket origins, slow clients, and the operator
token. A real ``seaskin-host monitor`` process, a real router, a stand-in gateway with
a real command queryable."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from seaskin_host.topside.access import FINGER_BURST, FINGER_RATE
from support import script

from .attack import command, host_port, origin, request, ws_handshake
from .fake_gateway import FakeGateway, Pump
from .procs import Proc

FINGERS = ("f0", "f1", "f2", "f3")
TIMEOUT_S = 2.0  # the monitor's --client-timeout here


@pytest.fixture(scope="module")
def gateway(router: str) -> Iterator[FakeGateway]:
    g = FakeGateway(router, "rov1", FINGERS)
    with Pump([g], rate_hz=50.0):
        yield g
    g.close()


def start_monitor(router: str, *extra: str) -> Proc:
    return Proc([script("seaskin-host"), "monitor", "--mode", "client", "--connect", router,
                 "--port", "0", "--client-timeout", str(TIMEOUT_S), *extra])


def wait_vehicle(url: str) -> None:
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        status, state, _ = request(url, "GET", "/api/state")
        if status == 200 and state["vehicles"] and len(state["vehicles"][0]["fingers"]) == 4:
            return
        time.sleep(0.1)  # polling an HTTP endpoint: no event to await
    raise AssertionError(f"no rov1 with 4 fingers on {url}")


@pytest.fixture(scope="module")
def monitor(router: str, gateway: FakeGateway) -> Iterator[str]:
    with start_monitor(router) as proc:
        url = proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)
        wait_vehicle(url)
        yield url


TARE = {"vehicle": "rov1", "finger": "f1", "command": "tare"}


def test_a_rebound_host_name_is_refused_everywhere(monitor: str, gateway: FakeGateway) -> None:
    """DNS rebinding: the page at evil.example resolves to 127.0.0.1; its requests carry
    its own name as Host and Origin."""
    _, port = host_port(monitor)
    evil = f"evil.example:{port}"
    sent = len(gateway.commands)
    status, answer = command(monitor, TARE, Host=evil, Origin=f"http://{evil}")
    assert status == 421 and "host" in answer["reason"]
    for path in ("/api/state", "/", "/api/config"):
        assert request(monitor, "GET", path, {"Host": evil})[0] == 421
    assert ws_handshake(monitor, {"Host": evil, "Origin": f"http://{evil}"})[0] == 421
    assert request(monitor, "GET", "/api/state", {"Host": f"127.0.0.1:{port + 1}"})[0] == 421
    assert len(gateway.commands) == sent
    status, answer = command(monitor, TARE)  # the page's own: passes
    assert status == 200 and answer["result"] == "applied"
    assert len(gateway.commands) == sent + 1
    _, state, _ = request(monitor, "GET", "/api/state")
    assert state["monitor"]["hosts_refused"] >= 5


@pytest.mark.parametrize("bad", ["", "null", "http://evil.example",
                                 "http://127.0.0.1:1", "file://", "http://localhost.evil"])
def test_commands_only_from_the_pages_own_origin(monitor: str, gateway: FakeGateway,
                                                 bad: str) -> None:
    sent = len(gateway.commands)
    status, answer = command(monitor, TARE, Origin=bad)
    assert status == 403 and answer["result"] == "error"
    assert len(gateway.commands) == sent


@pytest.mark.parametrize("cmd", ["stop", "start", "set_rate", "status", "reboot"])
def test_only_tare_unless_enabled(monitor: str, gateway: FakeGateway, cmd: str) -> None:
    sent = len(gateway.commands)
    status, answer = command(monitor, {**TARE, "command": cmd})
    assert status == 403 and "not enabled" in answer["reason"]
    assert len(gateway.commands) == sent


@pytest.mark.parametrize("body", [b"[]", b'"x"', b"{" * 5000, b'{"vehicle": 5}',
                                  b'{"vehicle": "rov1", "finger": ["f0"]}',
                                  b'{"vehicle": "rov1", "finger": "f0", "command": NaN}',
                                  b"{" + b" " * 8000 + b"}"])
def test_malformed_commands_are_refused_not_crashed(monitor: str, gateway: FakeGateway,
                                                    body: bytes) -> None:
    sent = len(gateway.commands)
    status, _ = command(monitor, body)
    assert status in (400, 413)
    assert len(gateway.commands) == sent


def test_unknown_vehicles_and_fingers_are_not_queried(monitor: str,
                                                      gateway: FakeGateway) -> None:
    sent = len(gateway.commands)
    for body in ({**TARE, "vehicle": "rov9"}, {**TARE, "finger": "f9"}):
        assert command(monitor, body)[0] == 404
    assert len(gateway.commands) == sent


def test_tares_are_rate_limited_per_finger(monitor: str, gateway: FakeGateway) -> None:
    sent = len(gateway.commands)
    t0 = time.monotonic()
    answers = [command(monitor, {**TARE, "finger": "f0"}) for _ in range(20)]
    elapsed = time.monotonic() - t0
    ok = [a for s, a in answers if s == 200]
    limited = [a for s, a in answers if s == 429]
    assert len(ok) + len(limited) == 20
    assert FINGER_BURST <= len(ok) <= FINGER_BURST + elapsed * FINGER_RATE + 1
    assert f"at most {FINGER_RATE:g} command a second per finger" in limited[0]["reason"]
    assert command(monitor, {**TARE, "finger": "f2"})[0] == 200  # another finger: its own
    assert len(gateway.commands) == sent + len(ok) + 1


@pytest.mark.parametrize("bad", [None, "null", "http://evil.example", "https://evil.example"])
def test_the_websocket_refuses_other_origins(monitor: str, bad: str | None) -> None:
    host, port = host_port(monitor)
    headers = {"Host": f"{host}:{port}", **({"Origin": bad} if bad is not None else {})}
    status, sock = ws_handshake(monitor, headers)
    sock.close()
    assert status == 403


def test_the_websocket_serves_its_own_page(monitor: str) -> None:
    host, port = host_port(monitor)
    status, sock = ws_handshake(monitor, {"Host": f"{host}:{port}", "Origin": origin(monitor)})
    sock.close()
    assert status == 101


def test_a_slow_http_client_is_cut(monitor: str) -> None:
    """Headers that never end (slowloris) and a connection that never asks."""
    host, port = host_port(monitor)
    socks = [socket.create_connection((host, port)) for _ in range(2)]
    socks[0].sendall(b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
    t0 = time.monotonic()
    for s in socks:
        s.settimeout(TIMEOUT_S * 10)  # a failure detector, not the bound under test
        assert s.recv(1024) == b"", "the connection was left open"
        s.close()
    assert time.monotonic() - t0 < TIMEOUT_S * 10


def test_commands_beyond_loopback_need_the_operator_token(router: str, gateway: FakeGateway,
                                                          tmp_path: Path) -> None:
    token = "correct-horse-battery-staple-42"
    (tmp_path / "token").write_text(token + "\n")
    with start_monitor(router, "--require-token", "--token-file",
                       str(tmp_path / "token")) as proc:
        url = proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)
        wait_vehicle(url)
        assert request(url, "GET", "/api/config")[1]["login"] is True
        sent = len(gateway.commands)
        assert command(url, TARE)[0] == 401
        assert command(url, TARE, Authorization="Bearer wrong-token-000000")[0] == 401
        status, _, _ = request(url, "POST", "/api/login",
                               {"Content-Type": "application/json", "Origin": origin(url)},
                               b'{"token": "wrong-token-000000"}')
        assert status == 401
        assert len(gateway.commands) == sent
        status, answer, resp = request(
            url, "POST", "/api/login", {"Content-Type": "application/json",
                                        "Origin": origin(url)},
            json.dumps({"token": token}).encode())
        assert status == 200, answer
        cookie = resp.getheader("Set-Cookie") or ""
        assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and token not in cookie
        status, answer = command(url, TARE, Cookie=cookie.split(";", 1)[0])
        assert status == 200 and answer["result"] == "applied"
        status, answer = command(url, {**TARE, "finger": "f3"},
                                 Authorization=f"Bearer {token}")
        assert status == 200 and answer["result"] == "applied"
        assert len(gateway.commands) == sent + 2
        output = "\n".join(proc.drain())
    assert token not in output  # configured: never printed, never logged


def test_a_made_token_is_printed_once_at_start(router: str, gateway: FakeGateway) -> None:
    with start_monitor(router, "--require-token") as proc:
        token = proc.wait_for(r"dashboard: operator token .*: (\S+)$", 30).group(1)
        url = proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)
        assert token not in url
        wait_vehicle(url)
        status, answer = command(url, TARE, Authorization=f"Bearer {token}")
        assert status == 200, answer
        lines: list[Any] = proc.drain()
    assert sum(token in line for line in lines) == 1


@pytest.mark.browser
def test_the_page_asks_for_the_token_once_and_tares(router: str, gateway: FakeGateway,
                                                     tmp_path: Path) -> None:
    from .browser import dashboard, panel, wait_field

    token = "page-login-token-0123456789"
    (tmp_path / "token").write_text(token)
    with start_monitor(router, "--require-token", "--token-file",
                       str(tmp_path / "token")) as proc:
        url = proc.wait_for(r"dashboard: (http://\S+)", 30).group(1)
        with dashboard(url, len(FINGERS)) as page:
            asked: list[str] = []

            def on_dialog(dialog: Any) -> None:
                asked.append(dialog.message)
                dialog.accept(token)

            page.on("dialog", on_dialog)
            sent = len(gateway.commands)
            page.click(f'{panel("rov1", "f3")} [data-action="tare"]')
            wait_field(page, "rov1", "f3", "tare", "t === 'applied'")
            page.click(f'{panel("rov1", "f2")} [data-action="tare"]')
            wait_field(page, "rov1", "f2", "tare", "t === 'applied'")
            assert len(asked) == 1 and "token" in asked[0]  # then the session cookie
            assert token not in page.url
        assert len(gateway.commands) == sent + 2
