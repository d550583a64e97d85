"""Grip intelligence: the slip detector's benchmark.

    seaskin-host grip evaluate [--grasps 300] [--models models] [--out build/grip-eval]
                               [--plot docs/img/grip_slip.png] [--seed 100000]
                               [--drops N | --assist] [--workers 2]

Simulates held-out grasps (the simulator's ``grip`` scenario; seeds from --seed, never
the tuning seeds), runs them through the gateway's Pipeline with a model per skin serial,
and prints gross-slip detection, latency, incipient lead and false alarms beside the
fixed-μ friction cone; with ``--drops N`` (or ``--assist``: as many as --grasps) also
the drops with the assist off and servo on, closed loop (slow; ``seaskin-host
assist-eval`` prints that section alone); writes grip_eval.json, grip_eval.csv and a
plot of one slip.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "grip"
HELP = "grip intelligence: evaluate the slip detector on held-out simulated grasps"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from seaskin_host.grip.evaluate import EVAL_SEED0, GRASPS_PER_SCENARIO

    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    ev = sub.add_parser("evaluate", help="the slip detector against ground truth, beside "
                                         "the fixed-μ friction cone (a benchmark)")
    ev.add_argument("--grasps", type=int, default=300,
                    help="held-out grasps to simulate (default %(default)s)")
    ev.add_argument("--per-scenario", type=int, default=GRASPS_PER_SCENARIO,
                    help="grasps a simulated scenario (default %(default)s)")
    ev.add_argument("--seed", type=int, default=EVAL_SEED0,
                    help="the first scenario's seed (default %(default)s; 1..99 are the "
                         "tuning seeds and refused)")
    ev.add_argument("--models", type=Path, default=Path("models"),
                    help="model library: a model per skin serial (default %(default)s)")
    ev.add_argument("--out", type=Path, default=Path("build/grip-eval"),
                    help="folder for grip_eval.json and grip_eval.csv (default %(default)s)")
    ev.add_argument("--plot", type=Path, default=None,
                    help="the PNG of one slip (default <out>/grip_slip.png)")
    ev.add_argument("--drops", type=int, default=0, metavar="N",
                    help="also the drops section: N held-out grasps closed loop with the "
                         "assist off and servo on (slow; default 0: left out)")
    ev.add_argument("--assist", action="store_const", const=-1, dest="drops",
                    help="the drops section on as many grasps as --grasps")
    ev.add_argument("--workers", type=int, default=2,
                    help="processes for the drops section (default %(default)s)")
    ev.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError

    from seaskin_host.grip.evaluate import evaluate, plot_slip, sections, write_figures

    if args.grasps < 1:
        raise SeaskinError(f"--grasps {args.grasps}: must be at least 1")
    if args.drops == -1:
        args.drops = args.grasps
    if args.drops < 0:
        raise SeaskinError(f"--drops {args.drops}: must be 0 (none) or more")
    if args.workers < 1:
        raise SeaskinError(f"--workers {args.workers}: must be at least 1")
    if args.per_scenario < 1:
        raise SeaskinError(f"--per-scenario {args.per_scenario}: must be at least 1")
    if not args.models.is_dir():
        raise SeaskinError(f"--models {args.models}: no such folder (the model library, a "
                           "model per skin serial; the repository's models/)")

    def say(text: str) -> None:
        if not args.no_progress:
            print(text, file=sys.stderr, flush=True)

    say(f"grip evaluate: {args.grasps} held-out grasps from seed {args.seed}, models "
        f"{args.models}")
    ctx = evaluate(args.grasps, models=args.models, out=args.out, seed0=args.seed,
                   per_scenario=args.per_scenario, progress=say)
    ctx.drops, ctx.workers = args.drops, args.workers
    secs = [fn(ctx) for fn in sections(drops=args.drops > 0)]
    for s in secs:
        print(s.title)
        print("\n".join(s.lines))
        print()
    jp, cp = write_figures(ctx, secs, args.out)
    plot = args.plot or args.out / "grip_slip.png"
    wrote = [str(jp), str(cp)]
    if ctx.example is not None:
        wrote.append(str(plot_slip(ctx.example, plot)))
    print(f"{ctx.grasps} grasps, scenario seeds {ctx.seeds[0]}..{ctx.seeds[-1]} "
          f"(tuning seeds 1..99 not used), {ctx.seconds:.0f} s; wrote {', '.join(wrote)}")
    return 0
