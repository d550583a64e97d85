"""Zenoh settings for top-side tools: by default a client of the local router."""

from __future__ import annotations

import argparse
import dataclasses

from seaskin_gateway.zenoh_conf import ZenohSettings, settings_from_args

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
