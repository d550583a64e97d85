"""Train the tactile CNN (and the linear and MLP baselines) on a dataset; export ONNX + card.

The split is by trial: every sample of one load is in train, validation or test, never
two of them. The CNN is exported to ONNX, checked against torch on the test set, and
written with its model card (input contract, units, sha256, metrics on the held-out
trials, input statistics for the gateway's out-of-distribution flag).
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "train"
HELP = "train the CNN and baselines on a dataset; write model.onnx + card.json"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from seaskin_host.training.options import add_fit_arguments

    p.add_argument("--data", required=True, help="dataset folder (seaskin-host dataset build)")
    p.add_argument("--out", required=True, help="model folder to write, e.g. models/NAME")
    p.add_argument("--name", help="model name in the card (default: the folder's name)")
    p.add_argument("--no-baselines", action="store_true",
                   help="skip the linear and MLP baselines")
    add_fit_arguments(p)


def run(args: argparse.Namespace) -> int:
    import json

    from seaskin_host.dataset.store import load_dataset
    from seaskin_host.training.options import train_options

    ds = load_dataset(args.data)  # user errors first, before torch is imported
    opts = train_options(args, baselines=not args.no_baselines)

    from seaskin_host.training.metrics import format_scores
    from seaskin_host.training.pipeline import train_all

    out = Path(args.out)
    print(f"dataset {args.data}: {len(ds)} rows, {len(ds.trials)} trials")
    report = train_all(ds, out, args.name or out.resolve().name, opts, skin=args.skin)
    print(f"split by trial: {json.dumps(report.split)}")
    print(format_scores(report.scores))
    cnn = report.fits["cnn"]
    print(f"cnn: {cnn.epochs_run} epochs (best {cnn.best_epoch}), {cnn.seconds:.1f} s; "
          f"ONNX Runtime vs torch max |diff| {report.ort_max_diff:.2e}")
    print(f"wrote {out / report.card.model_file} and card.json "
          f"(sha256 {report.card.sha256[:12]}…) in {report.seconds:.1f} s")
    return 0
