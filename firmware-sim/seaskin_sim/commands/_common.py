"""Options and steps shared by the seaskin-sim subcommands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from seaskin_gateway.core.errors import SeaskinError

FORMATS = ("blf", "log", "asc")


def add_skin_options(p: argparse.ArgumentParser, rate: float = 500.0) -> None:
    p.add_argument("--seed", type=int, default=0, help="scenario and noise seed (default 0)")
    p.add_argument("--serial", default="SK-0001",
                   help="skin serial: seeds its fabrication variability (default SK-0001; "
                        "finger n>0 gets SERIAL.n)")
    p.add_argument("--skin", help="skin geometry TOML (default: the seed's 7-taxel skin)")
    p.add_argument("--rate", type=float, default=rate, help=f"sample rate, Hz (default {rate:g})")
    p.add_argument("--variability", type=float, default=1.0,
                   help="scale of fabrication variability (0 = the nominal design)")


def add_fault_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fault", action="append", default=[], metavar="NAME[:k=v,...]",
                   help="inject a fault (repeatable), e.g. drop:p=0.01 or "
                        "overload:start=2,duration=1.5,fz=40,node=0; see docs/simulator.md")
    p.add_argument("--fault-seed", type=int, default=0, help="seed of the faults (default 0)")


def add_file_options(p: argparse.ArgumentParser, out_required: bool = True) -> None:
    p.add_argument("--out", required=out_required, type=Path, help="output folder")
    p.add_argument("--format", choices=FORMATS, default="blf",
                   help="CAN log format (default blf)")
    p.add_argument("--t0", type=float, default=0.0,
                   help="bus time of the first sample, s (default 0; a Unix time must "
                        "be whole milliseconds for BLF)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_rate(rate: float) -> float:
    if not 1.0 <= rate <= 2000.0:
        raise SeaskinError(f"--rate {rate:g}: the MCU samples at 1..2000 Hz")
    return rate


def run_file_scenario(args: argparse.Namespace, name: str, options: dict[str, Any],
                      meta: dict[str, Any]) -> dict[str, Any]:
    """Build scenario ``name``, simulate it into ``args.out``, print a JSON line."""
    from ..engine import Simulation
    from ..faults import FaultSet
    from ..files import run_to_files
    from ..scenarios import build

    scenario = build(name, seed=args.seed, **options)
    faults = FaultSet(args.fault, args.fault_seed)
    sim = Simulation(scenario, check_rate(args.rate), args.seed, args.serial, args.skin,
                     faults, args.t0, variability=args.variability)
    summary = run_to_files(sim, args.out, f"taxels.{args.format}",
                           {"seed": args.seed, "variability": args.variability, **meta},
                           progress=not args.no_progress)
    print(json.dumps({"out": str(args.out), "frames": summary["frames"],
                      "duration_s": summary["duration_s"], "elapsed_s": summary["elapsed_s"],
                      **meta}))
    return summary
