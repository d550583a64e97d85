"""Replay a recorded CAN log onto a bus (python-can LogReader + MessageSync).

``--speed 1`` keeps the log's timing, ``--speed N`` plays N× faster, ``--speed max``
as fast as the bus takes frames. Frame faults (drop, duplicate, reorder, delay,
wrong-dlc, unknown-id, silence) may be injected on the way. Prints one line when it
starts and a JSON summary at the end.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._common import add_fault_options

NAME = "replay"
HELP = "replay a CAN log onto a bus at 1x, Nx or max speed, with faults"


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number or 'max'") from None
    if v <= 0:
        raise argparse.ArgumentTypeError("speed must be > 0")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, help="a python-can log (.blf, .log, .asc, …)")
    parser.add_argument("--interface", default="virtual", help="python-can interface")
    parser.add_argument("--channel", default="vcan0", help="bus channel")
    parser.add_argument("--speed", type=_speed, default=1.0, help="1, N or max (default 1)")
    add_fault_options(parser)


def run(args: argparse.Namespace) -> int:
    from ..faults import FaultSet
    from ..live import close_bus, open_bus, replay

    faults = FaultSet(args.fault, args.fault_seed)
    if not args.log.exists():
        from seaskin_gateway.core.errors import SeaskinError

        raise SeaskinError(f"{args.log}: no such log")
    bus = open_bus(args.interface, args.channel)
    speed = "max" if args.speed is None else f"{args.speed:g}x"
    try:
        stats = replay(args.log, bus, args.speed, faults,
                       f"seaskin-sim: replaying {args.log} on {args.interface} "
                       f"{args.channel} at {speed}")
    finally:
        close_bus(bus)
    print(json.dumps({"log": str(args.log), **stats.as_dict(), **faults.summary()}),
          flush=True)
    return 0
