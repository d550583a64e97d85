"""Command-line options shared by `train` and `ablate` (no torch import at parse time)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

#: Short per-skin fit methods (see .adapt), here so the CLI needs no torch import.
ADAPT_METHODS = ("linear", "finetune", "both", "input", "input+linear")
#: The input map's prior toward the identity, in loads' worth of data (see
#: .adapt.fit_input_map); chosen on tuning skins TUNE-01..03, not on the unseen ones.
MAP_RIDGE = 0.2

if TYPE_CHECKING:
    from .pipeline import TrainOptions


def add_fit_arguments(p: argparse.ArgumentParser, epochs: int = 40,
                      rows_per_epoch: int = 14000) -> None:
    g = p.add_argument_group("training")
    g.add_argument("--epochs", type=int, default=epochs, help="most epochs (default %(default)s)")
    g.add_argument("--patience", type=int, default=15,
                   help="stop after this many epochs without validation gain (%(default)s)")
    g.add_argument("--batch-size", type=int, default=256, help="(default %(default)s)")
    g.add_argument("--lr", type=float, default=3e-3, help="Adam learning rate (%(default)s)")
    g.add_argument("--seed", type=int, default=7, help="weights and shuffling seed (%(default)s)")
    g.add_argument("--split-seed", type=int, default=7, help="trial split seed (%(default)s)")
    g.add_argument("--test", type=float, default=0.2, help="test fraction of trials (%(default)s)")
    g.add_argument("--val", type=float, default=0.1,
                   help="validation fraction of trials, for early stopping (%(default)s)")
    g.add_argument("--rows-per-epoch", type=int, default=rows_per_epoch,
                   help="train each epoch on a fresh random subset of this many rows (hold "
                        "samples of one load are near-copies; 0: all rows; default "
                        "%(default)s)")
    g.add_argument("--schedule", choices=("cosine", "plateau"), default="cosine",
                   help="learning-rate schedule (default %(default)s)")
    g.add_argument("--weight-decay", type=float, default=0.0, help="AdamW weight decay")
    g.add_argument("--threads", type=int, default=1,
                   help="torch threads (default 1: faster than 2 on a shared 2-core machine; "
                        "0 = one per CPU)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--skin", help="skin geometry TOML (default: the seed's seven-taxel skin)")


def train_options(args: argparse.Namespace, baselines: bool = True) -> TrainOptions:
    from seaskin_gateway.core.errors import SeaskinError

    from .fit import FitConfig
    from .pipeline import TrainOptions

    for name in ("epochs", "batch_size"):
        if getattr(args, name) < 1:
            raise SeaskinError(f"--{name.replace('_', '-')} must be at least 1")
    fit = FitConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                    patience=args.patience, seed=args.seed, threads=args.threads,
                    progress=not args.no_progress, rows_per_epoch=args.rows_per_epoch,
                    schedule=args.schedule, weight_decay=args.weight_decay)
    return TrainOptions(fit=fit, test=args.test, val=args.val, split_seed=args.split_seed,
                        baselines=baselines)
