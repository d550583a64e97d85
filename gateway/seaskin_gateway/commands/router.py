"""Run a Zenoh router in this process (there is no zenohd on PyPI).

Gateways and monitors attach to it as clients. On BlueOS the vehicle's own router is
used instead. Stops on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import threading

from ..zenoh_conf import add_zenoh_arguments, settings_from_args

NAME = "router"
HELP = "run a Zenoh router (for gateways and monitors in client mode)"
log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser, default_mode="router")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0: run until signalled)")


def run(args: argparse.Namespace) -> int:
    settings = settings_from_args(args)
    if not settings.listen and settings.config_file is None:
        settings = dataclasses.replace(settings, listen=("tcp/127.0.0.1:7447",))
    session = settings.open()
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    log.info("zenoh router up (%s), zid %s", settings.describe(), session.info.zid())
    print(f"zenoh router listening: {', '.join(settings.listen) or 'from config'}", flush=True)
    stop.wait(args.duration if args.duration > 0 else None)
    session.close()
    return 0
