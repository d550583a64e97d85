"""The extension's page in BlueOS: ``/register_service`` and a small status page.

BlueOS's helper scans the host's ports for HTTP servers and asks each for
``GET /register_service`` (docs: blueos.cloud, development/extensions, "Web interface /
HTTP server"). The JSON it reads: ``name``, ``description``, ``icon`` (a Material Design
Icons name, ``mdi-…``), ``company``, ``version``, ``webpage``, ``api``; optional
``route``, ``extra_query``, ``avoid_iframes``, ``new_page``, ``works_in_relative_paths``.
With ``new_page: false`` the sidebar entry opens ``/`` of this server in BlueOS's frame.

The gateway's edge install has no web framework (aiohttp comes with the top-side tools),
so this is a stdlib ``http.server`` in a daemon thread, a :class:`Sink` that keeps the
latest health, status and depth payloads: ``/`` (a page that polls ``/api/state`` each
second), ``/api/state`` (JSON), ``/register_service``. The full dashboard (taxel heatmaps,
commands) is the top-side's ``seaskin-host`` dashboard, which reads the same Zenoh keys.

``[blueos] log_folder`` also writes the gateway's log there (rotating, 3 × 5 MB), beside
docker's own capture of stdout/stderr, which BlueOS shows.
"""

from __future__ import annotations

import json
import logging
import logging.handlers
import threading
from collections.abc import Mapping, Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from .. import __version__
from ..core import schema
from ..core.depth import depth_m
from ..core.gateway_config import GatewayConfig
from ..core.types import DepthReading
from ..sinks.base import Sink

log = logging.getLogger(__name__)
ICON = "mdi-hand-back-right"


def register_service(version: str = __version__) -> dict[str, Any]:
    """What BlueOS's helper reads at ``/register_service``."""
    return {
        "name": "seaskin",
        "description": "Tactile skin for the gripper: grip wrench, contact, slip and "
                       "alarms from the fingers' skins",
        "icon": ICON,
        "company": "seaskin",
        "version": version,
        "webpage": "https://github.com/seaskin/seaskin",
        "api": "/api/state",
        "new_page": False,
        "works_in_relative_paths": True,
    }


_PAGE = """<!doctype html><html><head><meta charset="utf-8"><title>seaskin</title>
<style>body{font-family:sans-serif;margin:1em;background:#0b1e2d;color:#e8f1f8}
td,th{padding:.2em .6em;text-align:left}pre{font-size:.8em}</style></head><body>
<h2>seaskin gateway</h2><div id="z"></div><table id="t"></table><pre id="d"></pre>
<script>
async function tick(){try{const r=await fetch('api/state');const s=await r.json();
document.getElementById('z').textContent=s.zenoh+' · '+(s.depth?('depth '+
s.depth.depth_m.toFixed(2)+' m from '+s.depth.source):'depth unknown');
let h='<tr><th>finger</th><th>contact</th><th>baseline</th><th>flags</th><th>Hz</th></tr>';
for(const f of s.status){h+='<tr><td>'+f.finger+'</td><td>'+f.contact+'</td><td>'+
f.baseline+'</td><td>'+f.flags.join(' ')+'</td><td>'+f.rate_hz.toFixed(0)+'</td></tr>'}
document.getElementById('t').innerHTML=h;
document.getElementById('d').textContent=JSON.stringify(s.health,null,1)}catch(e){}}
setInterval(tick,1000);tick();</script></body></html>"""


class BlueosPage(Sink):
    name = "blueos"

    def __init__(self, cfg: GatewayConfig, zenoh_note: str = "") -> None:
        b = cfg.blueos
        self.vehicle = cfg.vehicle
        self.zenoh_note = zenoh_note
        self._lock = threading.Lock()
        self._health: Mapping[str, Any] = {}
        self._status: list[Mapping[str, Any]] = []
        self._depth: dict[str, Any] | None = None
        self._file: logging.Handler | None = None
        if b.log_folder is not None:
            self._file = _log_file(b.log_folder)
        page = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                path = self.path.split("?", 1)[0]
                if path == "/register_service":
                    self._send(200, "application/json", json.dumps(register_service()))
                elif path in ("/api/state", "/api/state/"):
                    self._send(200, "application/json", schema.dumps(page.state()).decode())
                elif path in ("/", "/index.html"):
                    self._send(200, "text/html; charset=utf-8", _PAGE)
                else:
                    self._send(404, "text/plain", "not found")

            def _send(self, code: int, ctype: str, body: str) -> None:
                data = body.encode()
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, format: str, *args: Any) -> None:
                log.debug("page: " + format, *args)

        try:
            self.server = ThreadingHTTPServer((b.host, b.port), Handler)
        except OSError as exc:
            from ..core.errors import ConfigError

            raise ConfigError(cfg.source, "blueos.port",
                              f"cannot serve the BlueOS page on {b.host}:{b.port}: {exc}"
                              ) from None
        self.server.daemon_threads = True
        self.port = int(self.server.server_address[1])
        self._thread = threading.Thread(target=self.server.serve_forever,
                                        kwargs={"poll_interval": 0.2}, daemon=True,
                                        name="blueos-page")
        self._thread.start()
        log.info("BlueOS page on %s:%d (/register_service)", b.host, self.port)

    def describe(self) -> str:
        return f"blueos page :{self.port}"

    def state(self) -> dict[str, Any]:
        with self._lock:
            return {"vehicle": self.vehicle, "zenoh": self.zenoh_note,
                    "health": dict(self._health), "status": list(self._status),
                    "depth": self._depth}

    def on_health(self, health: Mapping[str, Any]) -> None:
        with self._lock:
            self._health = health

    def on_status(self, statuses: Sequence[Mapping[str, Any]]) -> None:
        with self._lock:
            self._status = list(statuses)

    def on_depth(self, readings: Sequence[DepthReading]) -> None:
        r = readings[-1]
        with self._lock:
            self._depth = schema.depth_payload(
                vehicle=self.vehicle, t=r.timestamp, pressure_pa=r.pressure_pa,
                depth_m=depth_m(r.pressure_pa), temperature_c=r.temperature_c,
                sensor_fault=r.sensor_fault, source=r.source, attitude=r.attitude)

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=2.0)
        if self._file is not None:
            logging.getLogger("seaskin_gateway").removeHandler(self._file)
            self._file.close()


def _log_file(folder: Path) -> logging.Handler:
    folder.mkdir(parents=True, exist_ok=True)
    h = logging.handlers.RotatingFileHandler(folder / "gateway.log", maxBytes=5_000_000,
                                             backupCount=3, encoding="utf-8")
    h.setLevel(logging.INFO)
    h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.getLogger("seaskin_gateway").addHandler(h)
    return h
