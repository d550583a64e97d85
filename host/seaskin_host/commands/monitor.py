"""Serve the live grip dashboard: every vehicle's fingers, depth, health, tare buttons.

Subscribes to ``seaskin/**`` over Zenoh (by default as a client of the router at
tcp/127.0.0.1:7447) and serves a page on http://127.0.0.1:PORT/ that updates over a
WebSocket. Stops on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from seaskin_gateway.core.schema import COMMANDS
from seaskin_gateway.zenoh_conf import add_zenoh_arguments

from ..topside.hub import Limits
from ..topside.server import ServerLimits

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
    access = parser.add_argument_group("who may watch and command")
    access.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                        help="another name (or address) the page may be reached by, "
                             "or NAME:PORT for a tunnel's or proxy's own port; loopback "
                             "names and the --host address always are")
    access.add_argument("--allow-command", action="append", default=[], metavar="NAME",
                        choices=[c for c in COMMANDS if c != "tare"],
                        help="let the page send this command too (only tare otherwise)")
    access.add_argument("--token-file", type=Path, metavar="FILE",
                        help="the operator token (commands need it beyond loopback; "
                             "without this file a token is made and printed at start)")
    access.add_argument("--require-token", action="store_true",
                        help="need the operator token for commands on loopback too")
    bounds = parser.add_argument_group("bounds")
    bounds.add_argument("--max-vehicles", type=int, default=Limits.max_vehicles, metavar="N",
                        help=f"vehicles shown at most (default {Limits.max_vehicles})")
    bounds.add_argument("--expire-after", type=float, default=Limits.expire_after_s,
                        metavar="S", help="forget a vehicle or finger silent this long "
                                          f"(default {Limits.expire_after_s:g})")
    bounds.add_argument("--max-clients", type=int, default=ServerLimits.max_clients,
                        metavar="N", help="pages at once (default "
                                          f"{ServerLimits.max_clients})")
    bounds.add_argument("--client-timeout", type=float,
                        default=ServerLimits.client_timeout_s, metavar="S",
                        help="cut a page that takes no update, or an HTTP client that "
                             "sends no request, for this long (default "
                             f"{ServerLimits.client_timeout_s:g})")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.config_files import load_skin
    from seaskin_gateway.core.errors import ConfigError

    from ..topside.access import AccessPolicy
    from ..topside.monitor import run_monitor
    from ..topside.server import DisplayOptions
    from ..topside.session import topside_settings

    if args.rate <= 0 or args.stale_after <= 0:
        raise ConfigError(None, "--rate/--stale-after", "must be positive")
    if args.max_vehicles < 1 or args.max_clients < 1:
        raise ConfigError(None, "--max-vehicles/--max-clients", "must be at least 1")
    if args.expire_after <= 0 or args.client_timeout <= 0:
        raise ConfigError(None, "--expire-after/--client-timeout", "must be positive")
    token = None
    if args.token_file is not None:
        try:
            token = args.token_file.read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(args.token_file, None, f"cannot read the token: {exc}") from None
        if len(token) < 12:
            raise ConfigError(args.token_file, None, "the token must have 12 characters "
                                                     "or more")
    policy, made = AccessPolicy.for_bind(args.host, extra_names=args.allow_host,
                                         commands=args.allow_command, token=token,
                                         require_token=args.require_token)
    limits = Limits(max_vehicles=args.max_vehicles, expire_after_s=args.expire_after)
    return run_monitor(topside_settings(args), load_skin(args.skin), args.host, args.port,
                       DisplayOptions(args.rate, args.stale_after), args.duration,
                       policy=policy, token_made=made, limits=limits,
                       server_limits=ServerLimits(max_clients=args.max_clients,
                                                  client_timeout_s=args.client_timeout))
