"""Fixtures shared by every suite: free ports, real buses, a real Zenoh router.

Everything here starts real components (python-can's ``remote`` server, a Zenoh router
in its own process) on 127.0.0.1 and stops them at teardown. Waiting is done on events
(a port accepting, a line printed), never on fixed sleeps. Plain helpers live in
``support.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from support import ARTIFACTS, Figures, free_port, script, stop_process, wait_port


@pytest.fixture
def port() -> int:
    return free_port()


@dataclass(frozen=True)
class RemoteBus:
    port: int
    channel: str  # ws://127.0.0.1:PORT/

    def bus(self, **kwargs: object):
        import can

        return can.Bus(interface="remote", channel=self.channel, **kwargs)


@pytest.fixture
def can_remote() -> Iterator[RemoteBus]:
    """A python-can ``remote`` server over a virtual bus, in its own process."""
    p = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "can_remote", "-i", "virtual", "-c", f"vbus{p}",
         "-H", "127.0.0.1", "-p", str(p)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(p, proc)
        yield RemoteBus(p, f"ws://127.0.0.1:{p}/")
    finally:
        stop_process(proc)


@dataclass(frozen=True)
class Router:
    port: int
    endpoint: str  # tcp/127.0.0.1:PORT

    def client_config_args(self) -> list[str]:
        return ["--mode", "client", "--connect", self.endpoint]


@pytest.fixture
def zenoh_router() -> Iterator[Router]:
    """A Zenoh router (``seaskin-gateway router``) in its own process."""
    p = free_port()
    endpoint = f"tcp/127.0.0.1:{p}"
    proc = subprocess.Popen([script("seaskin-gateway"), "router", "--listen", endpoint],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_port(p, proc)
        yield Router(p, endpoint)
    finally:
        stop_process(proc)


@pytest.fixture
def artifacts() -> Path:
    """Where tests save files a person may want to look at (screenshots, plots)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


def pytest_report_header() -> str:
    return f"seaskin tests; python {sys.version.split()[0]}; cpus {os.cpu_count()}"


@pytest.fixture
def figures(request: pytest.FixtureRequest) -> Figures:
    return Figures(request.node)


_FIGURES: list[str] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call":
        _FIGURES.extend(v for k, v in report.user_properties if k == "figure")


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if _FIGURES:
        terminalreporter.section("figures the tests measured")
        for line in _FIGURES:
            terminalreporter.write_line(line)
