"""Score an exported model on a dataset: R² and RMSE per axis, predicted-vs-true PNGs.

The model is loaded through its card (sha256 and taxel layout checked) and run with
ONNX Runtime on the gateway's tactile images, exactly as the gateway would.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "evaluate"
HELP = "R², RMSE and predicted-vs-true plots for a model on a dataset"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="model folder (model.onnx + card.json)")
    p.add_argument("--data", required=True, help="dataset folder")
    p.add_argument("--held-out", action="store_true",
                   help="score only the trials the model was tested on (the dataset must be "
                        "the one it was trained on; the split is re-made from its card)")
    p.add_argument("--plots", help="folder for the PNGs (default: <data>/eval-<model name>)")
    p.add_argument("--json", help="also write the metrics to this JSON file")
    p.add_argument("--skin", help="skin geometry TOML (default: the seed's seven-taxel skin)")


def run(args: argparse.Namespace) -> int:
    import json

    from seaskin_host.dataset.store import load_dataset
    from seaskin_host.evaluation.evaluate import evaluate_model
    from seaskin_host.evaluation.plots import plot_pred_vs_true
    from seaskin_host.training.metrics import format_scores

    ds = load_dataset(args.data)
    if args.held_out:
        from seaskin_gateway.modelfiles import load_card

        from seaskin_host.training.split import held_out_of

        ds = held_out_of(ds, load_card(args.model)[1].training.get("split", {}))
    ev = evaluate_model(args.model, ds, args.skin)
    print(f"model {ev.card.name} ({ev.card.sha256[:12]}…) on {args.data}: {len(ds)} rows, "
          f"{len(ds.trials)} trials")
    print(format_scores({ev.card.name: ev.scores}))
    plots = Path(args.plots) if args.plots else Path(args.data) / f"eval-{ev.card.name}"
    paths = plot_pred_vs_true(ev.true, ev.pred, ev.scores, plots,
                              f"{ev.card.name} on {Path(args.data).name}"
                              f"{' held-out' if args.held_out else ''} "
                              f"({len(ds.trials)} trials)")
    print(f"plots: {', '.join(str(p) for p in paths)}")
    if args.json:
        Path(args.json).write_text(json.dumps({"model": ev.card.name, "data": str(args.data),
                                               **ev.scores.to_json()}, indent=2) + "\n")
    return 0
