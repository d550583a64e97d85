"""Drops with the grip assist off and on (a benchmark; ``seaskin_host.grip.assist_eval``).

    seaskin-host assist-eval [--grasps 100] [--per-scenario 20] [--seed 200000]
                             [--models models]

Runs the same held-out simulated grasps closed loop with ``[grip] assist = "off"`` and
``"servo"`` and prints drops (per challenge), the grip force against the ceiling and
what the assist did. The same section is in ``seaskin-host grip evaluate --drops N``;
this command is kept as its stand-alone alias.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

NAME = "assist-eval"
HELP = "grip assist: drops with assist off vs servo on held-out simulated grasps"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from seaskin_host.grip.assist_eval import EVAL_SEED0

    p.add_argument("--grasps", type=int, default=100,
                   help="held-out grasps per mode (default %(default)s)")
    p.add_argument("--per-scenario", type=int, default=20,
                   help="grasps a simulated scenario (default %(default)s)")
    p.add_argument("--seed", type=int, default=EVAL_SEED0,
                   help="the first scenario's seed (default %(default)s; 1..99 tune)")
    p.add_argument("--models", type=Path, default=Path("models"),
                   help="model library: a model per skin serial (default %(default)s)")
    p.add_argument("--workers", type=int, default=2,
                   help="processes: (mode, scenario) jobs in parallel (default %(default)s)")
    p.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError

    from seaskin_host.grip.assist_eval import (
        assist_stop,
        dropped_needs,
        evaluate,
        gateway_config,
        table,
    )

    if args.grasps < 1 or args.per_scenario < 1:
        raise SeaskinError("--grasps and --per-scenario must be at least 1")
    if args.workers < 1:
        raise SeaskinError(f"--workers {args.workers}: must be at least 1")
    if args.seed < 100:
        raise SeaskinError(f"--seed {args.seed}: seeds 1..99 are the tuning seeds")
    if not args.models.is_dir():
        raise SeaskinError(f"--models {args.models}: no such folder (the model library)")

    def say(text: str) -> None:
        if not args.no_progress:
            print(text, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    figs = evaluate(args.grasps, models=args.models, seed0=args.seed,
                    per_scenario=args.per_scenario, progress=say,
                    workers=args.workers)
    gcfg = gateway_config("servo", args.models).grip
    ceiling = gcfg.force_ceiling_n
    margin, how = assist_stop(gcfg)
    print("\n".join(table(figs, ceiling, margin, how)))
    print("  the drops, each with its grasp's hold need:")
    print("\n".join(dropped_needs(figs, ceiling, margin)))
    print(f"{figs['off'].grasps} grasps per mode, seeds from {args.seed}, "
          f"{time.perf_counter() - t0:.0f} s")
    return 0
