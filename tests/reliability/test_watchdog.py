"""sd_notify from a real child process to a real datagram socket standing in for systemd."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest
from seaskin_gateway.watchdog import Watchdog, notify_address, watchdog_interval_s

CHILD = """
import time
from seaskin_gateway.watchdog import Watchdog
wd = Watchdog.from_environment()
wd.on_health({"counters": {"dropped": 3}, "rates_hz": {"samples": 1000.0}, "alarms": []})
end = time.monotonic() + 0.6
while time.monotonic() < end:          # the gateway's loop, turning every 10 ms
    wd.poll(time.monotonic())
    time.sleep(0.01)
wd.close()
"""

pytestmark = pytest.mark.serial  # counts what happens in wall time: alone


def _collect(sock: socket.socket, until: bytes, timeout: float = 15.0) -> list[bytes]:
    out: list[bytes] = []
    deadline = time.monotonic() + timeout
    sock.settimeout(0.2)
    while time.monotonic() < deadline and not any(until in m for m in out):
        try:
            out.append(sock.recv(4096))
        except TimeoutError:
            continue
    return out


def test_child_sends_ready_watchdog_and_stopping() -> None:
    """A child process stands for the gateway; an abstract datagram socket for systemd
    (path sockets such as /run/systemd/notify differ only in the address: see
    test_environment_parsing)."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    name = f"@seaskin-test-{os.getpid()}-{time.monotonic_ns()}"
    sock.bind("\0" + name[1:])
    env = {**os.environ, "NOTIFY_SOCKET": name, "WATCHDOG_USEC": "100000"}
    with sock:
        proc = subprocess.Popen([sys.executable, "-c", CHILD], env=env)
        try:
            msgs = _collect(sock, b"STOPPING=1")
        finally:
            proc.wait(30)
    assert proc.returncode == 0
    assert msgs and b"READY=1" in msgs[0] and f"MAINPID={proc.pid}".encode() in msgs[0]
    assert b"1000 samples/s, 3 dropped" in msgs[0]
    pings = sum(m == b"WATCHDOG=1" for m in msgs)
    assert 6 <= pings <= 16, msgs  # every 50 ms (half of WatchdogSec) over 0.6 s
    assert b"STOPPING=1" in msgs[-1]


def test_environment_parsing() -> None:
    assert notify_address({}) is None
    assert notify_address({"NOTIFY_SOCKET": "relative"}) is None
    assert notify_address({"NOTIFY_SOCKET": "@x"}) == "\0x"
    assert watchdog_interval_s({"WATCHDOG_USEC": "5000000"}) == 5.0
    assert watchdog_interval_s({"WATCHDOG_USEC": "5000000", "WATCHDOG_PID": "1"},
                               pid=2) is None
    assert watchdog_interval_s({"WATCHDOG_USEC": "0"}) is None
    wd = Watchdog.from_environment({})
    assert not wd.enabled
    wd.poll(0.0)
    assert wd.sent == 0


def test_a_systemd_that_does_not_read_never_blocks_the_loop() -> None:
    """Found by the SIGKILL test: with a blocking socket the gateway stalled once the
    (10-deep) datagram queue filled; now a full queue costs a notification, counted."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    name = f"@seaskin-test-full-{os.getpid()}-{time.monotonic_ns()}"
    sock.bind("\0" + name[1:])
    with sock:
        wd = Watchdog(notify_address({"NOTIFY_SOCKET": name}), 0.001)
        t0 = time.monotonic()
        for i in range(2000):  # far more than the queue holds
            wd.poll(i * 0.001)
        elapsed = time.monotonic() - t0
        wd.close()
    assert elapsed < 5.0
    assert wd.sent >= 2 and wd.errors > 0
