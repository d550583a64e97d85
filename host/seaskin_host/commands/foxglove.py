"""Serve every vehicle's grip streams to Foxglove (a live Foxglove WebSocket server).

Subscribes to ``seaskin/**`` over Zenoh (by default as a client of the router at
tcp/127.0.0.1:7447; ``--zenoh FILE`` first, then the flags) and serves them on
ws://127.0.0.1:8765 (Foxglove's default port) with the same channels as the dive log's
MCAP, so one layout (deploy/foxglove/seaskin-layout.json) shows both. Stops on Ctrl-C
or SIGTERM.
"""

from __future__ import annotations

import argparse

from seaskin_gateway.zenoh_conf import add_zenoh_arguments

NAME = "foxglove"
HELP = "serve the live grip streams to Foxglove (Zenoh -> Foxglove WebSocket)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser)
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on")
    parser.add_argument("--port", type=int, default=8765,
                        help="port to serve on (default 8765, Foxglove's; 0: any)")
    parser.add_argument("--scene-rate", type=float, default=30.0, metavar="HZ",
                        help="wrench arrows per second per vehicle (default 30)")
    parser.add_argument("--check", choices=("all", "slow"), default="all",
                        help="all (default): every payload is checked against its schema "
                             "before it goes out; slow: only status, depth, health and log "
                             "are, the per-sample wrench, taxels and grip go out as the "
                             "router delivers them (behind Zenoh access control only)")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0: run until signalled)")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import ConfigError

    from ..foxglove.serve import serve_foxglove
    from ..topside.session import topside_settings

    if not 0 < args.scene_rate <= 1000:
        raise ConfigError(None, "--scene-rate", "must be in (0, 1000] Hz")
    if not 0 <= args.port <= 65535:
        raise ConfigError(None, "--port", "must be 0..65535")
    if args.duration < 0:
        raise ConfigError(None, "--duration", "must not be negative")
    return serve_foxglove(topside_settings(args), args.host, args.port, args.scene_rate,
                          args.duration, check_samples=args.check == "all")
