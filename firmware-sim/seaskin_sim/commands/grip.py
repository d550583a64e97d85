"""Grasps that slip, to files: the CAN log plus the slip ground truth.

Writes DIR/taxels.blf (TAXEL frames of every finger, SKIN_STATUS, SKIN_ID, DEPTH),
DIR/reference.csv, DIR/loads.csv (= grasps.csv), DIR/slips.csv and DIR/grasps.csv
(columns: :mod:`seaskin_sim.scenarios.grip`), DIR/meta.json and DIR/faults.json. Truth
times are on the log's clock (``--t0`` + scenario time). ``--bench`` instead prints the
speed (simulated s per wall s) of grip and of the plain grasp scenario, in one run.
"""

from __future__ import annotations

import argparse
import json
import time

from ._common import add_fault_options, add_file_options, add_skin_options, check_rate

NAME = "grip"
HELP = "grasps that slip (friction physics) to a CAN log + slips.csv + grasps.csv"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_file_options(parser)
    parser.add_argument("--fingers", type=int, default=2, help="skin nodes (default 2)")
    parser.add_argument("--grasps", type=int, default=20, help="grasps (default 20)")
    parser.add_argument("--rest-s", type=float, default=1.0, help="open time between grasps")
    parser.add_argument("--vibration", type=float, default=1.0,
                        help="scale of thruster vibration and flow noise (0 = none)")
    parser.add_argument("--vibration-fraction", type=float, default=0.6,
                        help="share of grasps with the thrusters' vibration (default 0.6)")
    parser.add_argument("--slip-fraction", type=float, default=0.5,
                        help="share of grasps with a slip challenge (default 0.5)")
    parser.add_argument("--rotational-fraction", type=float, default=0.3,
                        help="share of the challenges that are in-hand torque (default 0.3)")
    parser.add_argument("--bench", action="store_true",
                        help="print simulated s per wall s of grip vs grasp (writes nothing)")
    add_skin_options(parser)
    add_fault_options(parser)


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError
    from seaskin_gateway.core.types import MAX_NODES

    from ..engine import Simulation
    from ..faults import FaultSet
    from ..files import run_to_files
    from ..scenarios import grip

    if not 1 <= args.fingers <= MAX_NODES:
        raise SeaskinError(f"--fingers {args.fingers}: the ICD has nodes 0..{MAX_NODES - 1}")
    if args.bench:
        return _bench(args)
    scenario = grip.build(nodes=args.fingers, seed=args.seed, grasps=args.grasps,
                          rest_s=args.rest_s, vibration=args.vibration,
                          vibration_fraction=args.vibration_fraction,
                          slip_fraction=args.slip_fraction,
                          rotational_fraction=args.rotational_fraction)
    sim = Simulation(scenario, check_rate(args.rate), args.seed, args.serial, args.skin,
                     FaultSet(args.fault, args.fault_seed), args.t0,
                     variability=args.variability)
    meta = {"fingers": args.fingers, "grasps": args.grasps}
    summary = run_to_files(sim, args.out, f"taxels.{args.format}",
                           {"seed": args.seed, "variability": args.variability, **meta},
                           progress=not args.no_progress)
    grip.write_truth(scenario, args.out, sim.t0)
    slips = [r for r in scenario.slips if r["node"] == 0]
    print(json.dumps({"out": str(args.out), "frames": summary["frames"],
                      "duration_s": summary["duration_s"], "elapsed_s": summary["elapsed_s"],
                      "slips": len(slips), "dropped": sum(r["dropped"] for r in slips),
                      **meta}))
    return 0


def _bench(args: argparse.Namespace) -> int:
    """Simulated seconds per wall second: grip (physics alone, and through the skins and
    framing) against grasp (through the skins and framing), the same fingers and rate."""
    import numpy as np

    from ..engine import Simulation
    from ..scenarios import build, grip

    figures: dict[str, float] = {}
    sc = grip.build(nodes=args.fingers, seed=args.seed, grasps=args.grasps)
    t = np.arange(0.0, sc.duration or 0.0, 1.0 / args.rate)
    start = time.perf_counter()
    for i in range(0, len(t), 30000):
        sc.conditions(t[i:i + 30000])
    figures["grip_physics_sim_s_per_wall_s"] = float(t[-1]) / (time.perf_counter() - start)
    for name in ("grip", "grasp"):
        scen = build(name, nodes=args.fingers, seed=args.seed, grasps=args.grasps,
                     duration=sc.duration)
        sim = Simulation(scen, check_rate(args.rate), args.seed)
        start = time.perf_counter()
        while not sim.done:
            sim.step(30000)
        figures[f"{name}_sim_s_per_wall_s"] = sim.t / (time.perf_counter() - start)
    figures["simulated_s"] = float(sc.duration or 0.0)
    figures["slips"] = float(sum(1 for r in sc.slips if r["node"] == 0))
    for key, value in figures.items():
        print(f"{key:>32}: {value:,.2f}")
    print(json.dumps({k: round(v, 2) for k, v in figures.items()}))
    return 0
