"""Stream a scenario onto a python-can bus in real time, as the skins' MCUs would.

Frames are paced by the sample clock; SKIN_CMD frames received on the same bus are
answered (start, stop, set rate, request status). One line ``seaskin-sim: streaming
…`` is printed (flushed) when streaming starts; at the end (``--duration``, the
scenario's end, or SIGINT/SIGTERM) one JSON line of what was sent and what every
fault did.
"""

from __future__ import annotations

import argparse
import json
import signal
from pathlib import Path
from typing import Any

from ._common import add_fault_options, add_skin_options, check_rate

NAME = "stream"
HELP = "stream a scenario onto a CAN bus in real time, answering SKIN_CMD"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", choices=("dive", "testbed", "idle", "grasp", "grip"),
                        default="grasp", help="what the skins feel (default grasp)")
    parser.add_argument("--interface", default="virtual",
                        help="python-can interface: virtual, remote, socketcan, … "
                             "(default virtual)")
    parser.add_argument("--channel", default="vcan0",
                        help="bus channel, e.g. can0 or ws://127.0.0.1:PORT/")
    parser.add_argument("--fingers", type=int, default=1, help="skin nodes (default 1)")
    parser.add_argument("--duration", type=float, help="stop after S seconds")
    parser.add_argument("--pressure-kpa", type=float, default=101.325,
                        help="ambient pressure for idle/grasp/testbed, kPa")
    parser.add_argument("--temperature-c", type=float, default=20.0, help="water °C")
    parser.add_argument("--depth-m", type=float, default=100.0, help="dive depth, m")
    parser.add_argument("--descent-m-s", type=float, default=1.0, help="dive speed, m/s")
    parser.add_argument("--wait-start", action="store_true",
                        help="send nothing but status until a START_STREAMING command")
    parser.add_argument("--grasps", type=int, default=500,
                        help="grip: grasps before the scenario ends (default 500)")
    parser.add_argument("--gripper-mavlink", metavar="URL",
                        help="grip: the gripper's servo on MAVLink, e.g. udpin:127.0.0.1:14660 "
                             "(DO_SET_SERVO / DO_GRIPPER; HEARTBEAT, SERVO_OUTPUT_RAW)")
    parser.add_argument("--servo-channel", type=int, default=9,
                        help="grip: the gripper's servo channel (default 9)")
    parser.add_argument("--opening-fraction", type=float, default=0.25,
                        help="grip: share of the linear challenges that are the pilot's "
                             "slow opening (default 0.25)")
    parser.add_argument("--truth", type=Path, metavar="DIR",
                        help="grip: write slips.csv and grasps.csv to DIR at the end")
    add_skin_options(parser)
    add_fault_options(parser)


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError
    from seaskin_gateway.core.types import MAX_NODES

    from ..engine import Simulation
    from ..faults import FaultSet
    from ..live import close_bus, open_bus, stream
    from ..scenarios import build

    if not 1 <= args.fingers <= MAX_NODES:
        raise SeaskinError(f"--fingers {args.fingers}: the ICD has nodes 0..{MAX_NODES - 1}")
    if args.duration is not None and args.duration <= 0:
        raise SeaskinError("--duration must be > 0")
    options: dict[str, Any] = {"nodes": args.fingers, "seed": args.seed,
                               "pressure_kpa": args.pressure_kpa,
                               "temperature_c": args.temperature_c}
    if args.scenario == "testbed":
        options.update(loads=200, endless=True)
    elif args.scenario == "dive":
        options.update(depth_m=args.depth_m, descent_m_s=args.descent_m_s)
    elif args.scenario == "grip":
        options.update(grasps=args.grasps, opening_fraction=args.opening_fraction)
    if args.scenario != "grip" and (args.gripper_mavlink or args.truth):
        raise SeaskinError("--gripper-mavlink and --truth need --scenario grip")
    scenario = build(args.scenario, **options)
    faults = FaultSet(args.fault, args.fault_seed)
    sim = Simulation(scenario, check_rate(args.rate), args.seed, args.serial, args.skin,
                     faults, 0.0, variability=args.variability)
    if args.wait_start:
        sim.streaming = [False] * sim.nodes
    bus = open_bus(args.interface, args.channel)
    link = None
    if args.gripper_mavlink:
        from ..gripper import GripperLink

        try:
            link = GripperLink(scenario, args.gripper_mavlink,  # type: ignore[arg-type]
                               args.servo_channel).start()
        except SeaskinError:
            close_bus(bus)
            raise

    def _stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _stop)
    stats = None
    try:
        stats = stream(sim, bus, args.duration,
                       f"seaskin-sim: streaming {args.scenario} on {args.interface} "
                       f"{args.channel}: {sim.nodes} finger(s) at {sim.rate_hz:g} Hz")
    except KeyboardInterrupt:
        pass
    finally:
        close_bus(bus)
        if link is not None:
            link.close()
    summary = {"scenario": args.scenario, "samples_per_node": sim.samples,
               "seq_next": sim.seq, "rate_hz": sim.rate_hz,
               **(stats.as_dict() if stats else {}), **faults.summary()}
    if link is not None:
        summary["gripper_commands"] = dict(link.commands)
    if args.truth:
        from ..scenarios import grip

        grip.write_truth(scenario, args.truth)  # type: ignore[arg-type]
        summary["truth"] = str(args.truth)
        rows: list[dict[str, Any]] = getattr(scenario, "slips", [])
        summary["slips"] = sum(1 for r in rows if r["node"] == 0)
    print(json.dumps(summary), flush=True)
    return 0
