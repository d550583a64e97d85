"""Fixtures for the top-side suites: a module-wide router and stand-in gateways."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator

import pytest
from support import free_port, script, stop_process, wait_port


@pytest.fixture(scope="module")
def router() -> Iterator[str]:
    """A Zenoh router process shared by one test module; yields its endpoint."""
    p = free_port()
    proc = subprocess.Popen([script("seaskin-gateway"), "router", "--listen",
                             f"tcp/127.0.0.1:{p}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_port(p, proc)
        yield f"tcp/127.0.0.1:{p}"
    finally:
        stop_process(proc)
