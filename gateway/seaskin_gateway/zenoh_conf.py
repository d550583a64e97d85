"""Zenoh session configuration: from a JSON5 file, then flags on top.

zenoh-python's habit: ``main(conf)`` takes a ``zenoh.Config`` built from ``--config``
(a zenohd-style JSON5 file) and then ``--mode``, ``--connect``, ``--listen`` flags.
Multicast scouting is off unless asked for: on an ROV and in tests, endpoints are
explicit (scouting would also leave loopback).
"""

from __future__ import annotations

import argparse
import json
import logging
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .core.errors import ConfigError

MODES = ("peer", "client", "router")
AUTO = "auto"  # a client of the router at `connect` if one answers, else a router there
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ZenohSettings:
    config_file: Path | None = None
    mode: str | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    scouting: bool = False
    extra: dict[str, Any] = field(default_factory=dict)  # JSON5 path -> value
    note: str = ""  # how mode "auto" was decided (empty otherwise)

    def to_config(self) -> Any:
        import zenoh

        if self.config_file is not None:
            if not self.config_file.exists():
                raise ConfigError(self.config_file, None, "Zenoh config file not found")
            try:
                conf = zenoh.Config.from_file(str(self.config_file))
            except Exception as exc:
                raise ConfigError(self.config_file, None, f"invalid Zenoh config: {exc}") from None
        else:
            conf = zenoh.Config()
        items: list[tuple[str, Any]] = []
        if self.mode is not None:
            if self.mode not in MODES:
                raise ConfigError(self.config_file, "mode", f"must be one of {MODES}")
            items.append(("mode", self.mode))
        if self.connect:
            items.append(("connect/endpoints", list(self.connect)))
        if self.listen:
            items.append(("listen/endpoints", list(self.listen)))
        if not self.scouting:
            items.append(("scouting/multicast/enabled", False))
        items.extend(self.extra.items())
        for path, value in items:
            try:
                conf.insert_json5(path, json.dumps(value))
            except Exception as exc:
                raise ConfigError(self.config_file, path, f"rejected by Zenoh: {exc}") from None
        return conf

    def open(self) -> Any:
        import zenoh

        conf = self.to_config()
        try:
            return zenoh.open(conf)
        except Exception as exc:
            raise ConfigError(self.config_file, None,
                              f"cannot open a Zenoh session ({self.describe()}): {exc}") from None

    def resolve(self, timeout_s: float = 0.5) -> ZenohSettings:
        """Mode ``auto`` decided: a client of the first ``connect`` endpoint where a router
        answers (BlueOS 1.4+ runs ``zenohd`` on tcp/127.0.0.1:7447), else a router of our
        own listening on the ``connect`` endpoints (where a vehicle without one expects
        it). Any other mode is returned as it is. Logged either way."""
        if self.mode != AUTO:
            return self
        if not self.connect:
            raise ConfigError(self.config_file, "zenoh.connect",
                              "mode \"auto\" needs the endpoint(s) to probe for a router")
        for ep in self.connect:
            if probe_endpoint(ep, timeout_s):
                note = f"the router at {ep} answered: a client of it"
                log.info("zenoh: %s", note)
                return replace(self, mode="client", connect=(ep,), note=note)
        note = (f"no router answered at {', '.join(self.connect)} within {timeout_s:g} s: "
                "our own router, listening there")
        log.info("zenoh: %s", note)
        return replace(self, mode="router", listen=self.connect, connect=(), note=note)

    def describe(self) -> str:
        parts = [f"mode={self.mode or 'peer'}"]
        if self.connect:
            parts.append("connect=" + ",".join(self.connect))
        if self.listen:
            parts.append("listen=" + ",".join(self.listen))
        return " ".join(parts)


def add_zenoh_arguments(parser: argparse.ArgumentParser, *, default_mode: str | None = None,
                        ) -> None:
    g = parser.add_argument_group("zenoh")
    g.add_argument("--zenoh", dest="zenoh_config", type=Path, metavar="FILE",
                   help="Zenoh JSON5 config file (flags below override it)")
    g.add_argument("--mode", dest="zenoh_mode", choices=MODES, default=default_mode,
                   help=f"Zenoh session mode (default: {default_mode or 'from file, or peer'})")
    g.add_argument("-e", "--connect", dest="zenoh_connect", action="append", default=[],
                   metavar="ENDPOINT", help="endpoint to connect to, e.g. tcp/127.0.0.1:7447")
    g.add_argument("-l", "--listen", dest="zenoh_listen", action="append", default=[],
                   metavar="ENDPOINT", help="endpoint to listen on")
    g.add_argument("--scouting", dest="zenoh_scouting", action="store_true",
                   help="enable multicast scouting (off by default)")


def settings_from_args(args: argparse.Namespace) -> ZenohSettings:
    return ZenohSettings(args.zenoh_config, args.zenoh_mode, tuple(args.zenoh_connect),
                         tuple(args.zenoh_listen), args.zenoh_scouting)


def client_settings(endpoints: Sequence[str]) -> ZenohSettings:
    """A client of the router(s) at ``endpoints``, no scouting."""
    return ZenohSettings(mode="client", connect=tuple(endpoints))


def probe_endpoint(endpoint: str, timeout_s: float) -> bool:
    """Whether something accepts a TCP connection at a Zenoh ``tcp/host:port`` endpoint
    within ``timeout_s`` (bounded; other protocols are never probed: False). Retried
    until the bound so that a router still starting is found."""
    proto, _, addr = endpoint.partition("/")
    host, _, port = addr.rpartition(":")
    if proto != "tcp" or not port.isdigit():
        return False
    host = host.strip("[]")
    end = time.monotonic() + timeout_s
    while True:
        left = end - time.monotonic()
        try:
            with socket.create_connection((host, int(port)), timeout=max(0.01, left)):
                return True
        except OSError:
            if time.monotonic() + 0.05 >= end:
                return False
            time.sleep(0.05)  # connection refused comes at once: try again shortly
