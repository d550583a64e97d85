"""Zenoh settings for top-side tools: by default a client of the local router."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import threading
from collections.abc import Callable
from typing import Any

from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.zenoh_conf import ZenohSettings, settings_from_args

log = logging.getLogger(__name__)

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"  # deploy/zenoh-router.json5


def topside_settings(args: argparse.Namespace) -> ZenohSettings:
    """The flags' settings. Without a config file the mode defaults to client (a
    peer attached to a router receives nothing from the router's other clients), and
    without endpoints it connects to the router at :data:`DEFAULT_ROUTER`."""
    s = settings_from_args(args)
    if s.config_file is None and s.mode is None:
        s = dataclasses.replace(s, mode="client")
    if s.config_file is None and not s.connect and not s.listen:
        s = dataclasses.replace(s, connect=(DEFAULT_ROUTER,))
    return s


def open_retrying(settings: ZenohSettings, stop: threading.Event, retry_s: float,
                  on_wait: Callable[[str], None]) -> tuple[Any, int] | None:
    """A Zenoh session, opened at the first attempt that works, one every ``retry_s``
    (the router may come up later), and how many attempts it took; None once ``stop``
    is set. ``on_wait`` gets each failed attempt's state; the first is logged."""
    attempts = 0
    while not stop.is_set():
        attempts += 1
        try:
            return settings.open(), attempts
        except ConfigError as exc:
            on_wait(f"connecting ({settings.describe()}): {exc.reason}")
            if attempts == 1:
                log.warning("zenoh: %s; retrying every %g s", exc.reason, retry_s)
            stop.wait(retry_s)
    return None
