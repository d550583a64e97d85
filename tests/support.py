"""Helpers shared by every suite (import as `from support import ...`).

Everything here starts real components (python-can's ``remote`` server, a Zenoh router
in its own process) on 127.0.0.1 and stops them at teardown. Waiting is done on events
(a port accepting, a line printed), never on fixed sleeps.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from seaskin_gateway.ports import free_ports as free_ports  # re-exported for the suites

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
ARTIFACTS = ROOT / "tests" / "artifacts"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, proc: subprocess.Popen[bytes] | None = None,
              timeout: float = 20.0) -> None:
    """Block until 127.0.0.1:port accepts a TCP connection (or the process dies)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"process exited with {proc.returncode} before port {port} opened")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.02)  # polling a port: there is no event to await
    raise TimeoutError(f"port {port} did not open within {timeout}s")


def stop_process(proc: subprocess.Popen[bytes], timeout: float = 10.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)


def script(name: str) -> str:
    """Path of a console script installed in this venv."""
    path = BIN / name
    if not path.exists():
        found = shutil.which(name)
        if found is None:
            raise FileNotFoundError(name)
        return found
    return str(path)


class Figures:
    """What a test measured, as lines for the run's summary (``figures("…")``).

    The lines travel in the test's report (``user_properties``), so they reach the
    summary from pytest-xdist's workers too, whose own output nobody sees."""

    def __init__(self, node: Any) -> None:
        self._node = node

    def __call__(self, line: str) -> None:
        self._node.user_properties.append(("figure", line.strip("\n")))
