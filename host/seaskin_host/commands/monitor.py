"""Serve the live grip dashboard: every vehicle's fingers, depth, health, tare buttons.

Subscribes to ``seaskin/**`` over Zenoh (by default as a client of the router at
tcp/127.0.0.1:7447) and serves a page on http://127.0.0.1:PORT/ that updates over a
WebSocket. Stops on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse

from seaskin_gateway.zenoh_conf import add_zenoh_arguments

NAME = "monitor"
HELP = "serve the live grip dashboard in the browser (Zenoh -> WebSocket)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser)
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on")
    parser.add_argument("--port", type=int, default=8080, help="port to serve on (0: any)")
    parser.add_argument("--rate", type=float, default=30.0, metavar="HZ",
                        help="display updates per second (alarms are never decimated)")
    parser.add_argument("--stale-after", type=float, default=1.0, metavar="S",
                        help="mark a finger stale after this long without data")
    parser.add_argument("--skin", metavar="TOML", help="skin geometry (default: seed-7)")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0: run until signalled)")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.config_files import load_skin
    from seaskin_gateway.core.errors import ConfigError

    from ..topside.monitor import run_monitor
    from ..topside.server import DisplayOptions
    from ..topside.session import topside_settings

    if args.rate <= 0 or args.stale_after <= 0:
        raise ConfigError(None, "--rate/--stale-after", "must be positive")
    return run_monitor(topside_settings(args), load_skin(args.skin), args.host, args.port,
                       DisplayOptions(args.rate, args.stale_after), args.duration)
