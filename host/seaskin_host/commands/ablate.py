"""The taxel-configuration study (dissertation Table 4.1): one CNN per configuration.

Each configuration keeps only its taxels (the others are zeroed in the tactile image),
trains on the same split by trial, and is scored on the same held-out trials. Prints the
table with the dissertation's R² beside ours, writes it as CSV, and checks its pattern.
"""

from __future__ import annotations

import argparse

NAME = "ablate"
HELP = "Table 4.1: R² per axis for the ten taxel configurations, with the published values"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from seaskin_host.training.options import add_fit_arguments

    p.add_argument("--data", required=True, help="dataset folder")
    p.add_argument("--csv", default="ablation.csv", help="CSV to write (default %(default)s)")
    p.add_argument("--only", action="append", metavar="CONFIG",
                   help="run only this configuration (repeatable), e.g. 'All'")
    add_fit_arguments(p, epochs=30, rows_per_epoch=8000)


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError

    from seaskin_host.ablation.configs import CONFIGURATIONS, by_name
    from seaskin_host.dataset.store import load_dataset
    from seaskin_host.training.options import train_options

    configs = list(CONFIGURATIONS)
    if args.only:
        try:
            configs = [by_name(n) for n in args.only]
        except KeyError as exc:
            names = ", ".join(repr(c.name) for c in CONFIGURATIONS)
            raise SeaskinError(f"--only: no configuration {exc}; choose from {names}") from None
    ds = load_dataset(args.data)
    opts = train_options(args, baselines=False)

    from seaskin_host.ablation.study import check_pattern, format_table, run_ablation, write_csv

    rows = run_ablation(ds, opts, configs, skin=args.skin)
    print(format_table(rows))
    print("(R² on held-out trials; published: Peltola 2022 Table 4.1, per-sample split)")
    for c in check_pattern(rows):
        print(f"{'holds ' if c.holds else 'FAILS '} {c.claim}: {c.detail}")
    print(f"wrote {write_csv(rows, args.csv)}")
    return 0
