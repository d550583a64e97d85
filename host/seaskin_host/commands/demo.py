"""Run the whole chain on this machine with no hardware, and serve the dashboard.

Starts a Zenoh router, a python-can ``remote`` server, the gateway (the demo config and
the shipped model), the simulator streaming a dive with three fingers, and the
dashboard; the gateway sends MAVLink to 127.0.0.1:14550 (where a ground station
listens). Prints the dashboard's URL; Ctrl-C, SIGTERM or --duration stop everything.
When the simulator finishes its scenario (a dive ends at the surface), it starts again.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "demo"
HELP = "run simulator -> gateway -> Zenoh/MAVLink -> dashboard on this machine"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0: run until Ctrl-C)")
    parser.add_argument("--port", type=int, help="dashboard port (default 8080, or any "
                        "free one if 8080 is taken; 0: any)")
    parser.add_argument("--router-port", type=int,
                        help="Zenoh router port (default 7447, or any free one if taken; "
                             "0: any)")
    parser.add_argument("--foxglove-port", type=int,
                        help="Foxglove WebSocket server port (default 8765, or any free one "
                             "if taken; 0: any; -1: no Foxglove server)")
    parser.add_argument("--can-port", type=int, default=0,
                        help="python-can remote server port (0: any free port)")
    parser.add_argument("--mavlink", default="udpout:127.0.0.1:14550", metavar="URL",
                        help="where the gateway sends MAVLink (pymavlink URL)")
    parser.add_argument("--scenario", default="dive", help="simulator scenario")
    parser.add_argument("--depth-m", type=float, default=30.0,
                        help="the dive's depth, m (default 30: grasps ~45 s in)")
    parser.add_argument("--descent-m-s", type=float, default=1.0,
                        help="the dive's descent and ascent speed, m/s")
    parser.add_argument("--fingers", type=int, default=3, help="simulated fingers")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="simulator fault, e.g. overload:start=5,fz=40 (repeatable)")
    parser.add_argument("--config", type=Path, metavar="TOML",
                        help="gateway config to start from (default: the demo's)")
    parser.add_argument("--model", type=Path, metavar="DIR",
                        help="model to run (default: the config's, models/seed7-cnn)")
    parser.add_argument("--workdir", type=Path, metavar="DIR",
                        help="where logs and the generated config go (default: a temp dir)")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import ConfigError

    from ..topside.demo import DemoOptions, run_demo

    if args.duration < 0:
        raise ConfigError(None, "--duration", "must be >= 0")
    if not 1 <= args.fingers <= 8:
        raise ConfigError(None, "--fingers", "must be 1..8")
    return run_demo(DemoOptions(
        duration_s=args.duration, dashboard_port=args.port, router_port=args.router_port,
        can_port=args.can_port, mavlink=args.mavlink, scenario=args.scenario,
        depth_m=args.depth_m, descent_m_s=args.descent_m_s,
        fingers=args.fingers, faults=tuple(args.fault), config=args.config,
        model=args.model, workdir=args.workdir, foxglove_port=args.foxglove_port))
