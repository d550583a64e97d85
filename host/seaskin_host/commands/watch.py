"""The grip numbers in a terminal (for a slow tether or SSH): one table per vehicle.

Subscribes over Zenoh like ``monitor`` (to everything but the taxels, the heaviest
stream) and redraws a few times a second. ``--once`` prints one snapshot and exits
(1 if nothing arrived).
"""

from __future__ import annotations

import argparse

from seaskin_gateway.zenoh_conf import add_zenoh_arguments

NAME = "watch"
HELP = "show every vehicle's grip wrench, alarms, depth and health in the terminal"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser)
    parser.add_argument("--rate", type=float, default=2.0, metavar="HZ",
                        help="redraws per second (default 2: light on a slow link)")
    parser.add_argument("--stale-after", type=float, default=1.0, metavar="S",
                        help="mark a finger stale after this long without data")
    parser.add_argument("--once", action="store_true",
                        help="print one snapshot once data has arrived, then exit")
    parser.add_argument("--wait", type=float, default=10.0, metavar="S",
                        help="with --once: how long to wait for data (default 10)")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0: run until Ctrl-C)")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import ConfigError

    from ..topside.session import topside_settings
    from ..topside.watch import watch_live, watch_once

    if args.rate <= 0 or args.stale_after <= 0:
        raise ConfigError(None, "--rate/--stale-after", "must be positive")
    settings = topside_settings(args)
    if args.once:
        return watch_once(settings, args.wait, args.stale_after)
    return watch_live(settings, args.rate, args.stale_after, args.duration)
