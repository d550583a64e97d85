"""A dive with several fingers: descent, grasps at depth, ascent, to files.

Writes DIR/taxels.blf (TAXEL frames of every finger, DEPTH at 20 Hz, SKIN_STATUS at
1 Hz), DIR/reference.csv (t,node,fx,fy,fz,tx,ty,tz), DIR/loads.csv (the grasps),
DIR/meta.json and DIR/faults.json.
"""

from __future__ import annotations

import argparse

from ._common import add_fault_options, add_file_options, add_skin_options, run_file_scenario

NAME = "dive"
HELP = "a dive with several fingers (descent, grasps, ascent) to a CAN log"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_file_options(parser)
    parser.add_argument("--fingers", type=int, default=2, help="skin nodes (default 2)")
    parser.add_argument("--depth-m", type=float, default=100.0, help="depth, m (default 100)")
    parser.add_argument("--descent-m-s", type=float, default=1.0,
                        help="descent and ascent speed, m/s (default 1)")
    parser.add_argument("--grasps", type=int, default=6, help="grasps at depth (default 6)")
    parser.add_argument("--surface-c", type=float, default=20.0,
                        help="surface water temperature, °C")
    parser.add_argument("--deep-c", type=float, default=4.0, help="deep water temperature, °C")
    add_skin_options(parser)
    add_fault_options(parser)


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError
    from seaskin_gateway.core.types import MAX_NODES

    if not 1 <= args.fingers <= MAX_NODES:
        raise SeaskinError(f"--fingers {args.fingers}: the ICD has nodes 0..{MAX_NODES - 1}")
    if args.depth_m < 0 or args.descent_m_s <= 0:
        raise SeaskinError("--depth-m must be >= 0 and --descent-m-s > 0")
    run_file_scenario(args, "dive",
                      {"nodes": args.fingers, "depth_m": args.depth_m,
                       "descent_m_s": args.descent_m_s, "grasps": args.grasps,
                       "surface_c": args.surface_c, "deep_c": args.deep_c},
                      {"fingers": args.fingers, "depth_m": args.depth_m})
    return 0
