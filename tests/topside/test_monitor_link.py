"""A monitor started before its router serves the page at once, says it is connecting,
and shows the data once the router and a gateway come up."""

from __future__ import annotations

import json
import subprocess
import time
import urllib.request
from typing import Any

from support import free_port, script, stop_process, wait_port

from .fake_gateway import FakeGateway, Pump
from .procs import Proc


def state(url: str) -> dict[str, Any]:
    with urllib.request.urlopen(url + "api/state", timeout=5) as r:
        return dict(json.load(r))


def wait_state(url: str, test: Any, timeout: float = 20.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        s = state(url)
        if test(s):
            return s
        assert time.monotonic() < deadline, s
        time.sleep(0.1)  # polling an HTTP endpoint: no event to await


def test_monitor_before_its_router() -> None:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    with Proc([script("seaskin-host"), "monitor", "--mode", "client", "--connect", endpoint,
               "--port", "0"]) as monitor:
        url = monitor.wait_for(r"dashboard: (http://\S+)", 30).group(1)
        s = state(url)
        assert s["zenoh"].startswith("connecting") and s["vehicles"] == []
        with urllib.request.urlopen(urllib.request.Request(
                url + "api/command", data=b'{"vehicle": "rov1", "finger": "f0"}',
                headers={"Content-Type": "application/json", "Origin": url.rstrip("/")}),
                timeout=10) as r:
            answer = json.load(r)
        assert answer["result"] == "error" and "not connected to Zenoh" in answer["reason"]
        router = subprocess.Popen([script("seaskin-gateway"), "router", "--listen", endpoint],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait_port(port, router)
            wait_state(url, lambda s: s["zenoh"] == "connected")
            g = FakeGateway(endpoint, "rov1", ("f0",))
            g.set("f0", fz=4.5)
            try:
                with Pump([g], rate_hz=50.0):
                    s = wait_state(url, lambda s: s["vehicles"] and
                                   s["vehicles"][0]["fingers"][0]["fz"] == 4.5)
            finally:
                g.close()
        finally:
            stop_process(router)
