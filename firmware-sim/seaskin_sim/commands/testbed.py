"""The calibration protocol of §4.5.3–4.5.4 on a simulated testbed.

N random loads (fx, fy ∈ [−5, 5] N, fz ∈ [0, 10] N, τz ∈ [−30, 30] N·mm), each
baseline → ramp → 2 s hold → ramp-down, at 500 Hz. Writes DIR/taxels.blf (or .log,
.asc), DIR/reference.csv (t,fx,fy,fz,tx,ty,tz: s, N, N·m, on the log's clock),
DIR/loads.csv (the ground truth per load), DIR/meta.json and DIR/faults.json.
"""

from __future__ import annotations

import argparse

from ..scenarios.testbed import DESIGNS, designed_count
from ._common import add_fault_options, add_file_options, add_skin_options, run_file_scenario

NAME = "testbed"
HELP = "the calibration protocol: N random loads to a CAN log and reference.csv"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_file_options(parser)
    parser.add_argument("--loads", type=int, default=1000, help="number of loads (default 1000)")
    parser.add_argument("--pressure-kpa", type=float, default=101.325,
                        help="chamber pressure, absolute kPa (default 101.325)")
    parser.add_argument("--temperature-c", type=float, default=20.0,
                        help="water temperature, °C (default 20)")
    parser.add_argument("--jitter-mm", type=float, default=0.25,
                        help="contact-centre jitter between loads, 1 σ mm (default 0.25)")
    parser.add_argument("--hold-s", type=float, default=2.0, help="hold per load, s (default 2)")
    parser.add_argument("--baseline-s", type=float, default=0.6,
                        help="unloaded time before each load's ramp, s (default 0.6)")
    parser.add_argument("--offset-mm", type=float, default=0.0,
                        help="contact centre this far off the calibrated one, random "
                             "direction per load, mm (default 0)")
    parser.add_argument("--load-scale", type=float, default=1.0,
                        help="scale every load range by this (default 1: fx, fy ±5 N, fz "
                             "0..10 N, τz ±30 N·mm)")
    parser.add_argument("--design", choices=DESIGNS, default="random",
                        help="which loads come first: random (none: all uniform in the box) "
                             "or corners (the box's 16 corners, then its centre: the set for "
                             "a short per-skin fit; --loads 25 leaves 8 uniform loads after "
                             "them, 5 for the fit's held-out test); meta.json records "
                             "design and designed_loads (default random)")
    add_skin_options(parser)
    add_fault_options(parser)


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError

    if args.loads < 1:
        raise SeaskinError(f"--loads {args.loads}: need at least one load")
    if not 0.0 < args.pressure_kpa <= 100_000:
        raise SeaskinError(f"--pressure-kpa {args.pressure_kpa:g}: must be in (0, 100000]")
    if args.hold_s <= 0 or args.baseline_s <= 0 or args.jitter_mm < 0 or args.offset_mm < 0:
        raise SeaskinError("--hold-s and --baseline-s must be > 0, --jitter-mm and "
                           "--offset-mm >= 0")
    if not 0 < args.load_scale <= 10:
        raise SeaskinError(f"--load-scale {args.load_scale:g}: must be in (0, 10]")
    run_file_scenario(args, "testbed",
                      {"loads": args.loads, "pressure_kpa": args.pressure_kpa,
                       "temperature_c": args.temperature_c, "jitter_mm": args.jitter_mm,
                       "hold_s": args.hold_s, "baseline_s": args.baseline_s,
                       "offset_mm": args.offset_mm, "load_scale": args.load_scale,
                       "design": args.design},
                      {"loads": args.loads, "pressure_kpa": args.pressure_kpa,
                       "temperature_c": args.temperature_c, "offset_mm": args.offset_mm,
                       "load_scale": args.load_scale, "design": args.design,
                       "designed_loads": designed_count(args.design, args.loads)})
    return 0
