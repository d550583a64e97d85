"""Score models: on a dataset, on novelties (the OOD flag), on unseen skins, on a dive.

    evaluate --model M --data DS [--held-out]          R², RMSE, predicted-vs-true PNGs
    evaluate --model M --data DS --held-out --novelty [--other-skin DS …] [--offset DS]
             [--beyond DS] [--conditions DS]           OOD false alarms and detections
    evaluate --model GENERIC --skins DS … [--short-fit 20] [--adapt input,finetune]
                                                       generic vs short fit vs full
    evaluate --dive DIR --models MODELS                the dive accuracy benchmark

Models are loaded through their cards (sha256 and taxel layout checked) and run with
ONNX Runtime on the gateway's tactile images, or (--dive) through the gateway's replay.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from seaskin_host.dataset.store import Dataset

NAME = "evaluate"
HELP = "score a model: dataset R²/RMSE, OOD novelties, unseen skins, dive benchmark"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", help="model folder (model.onnx + card.json)")
    p.add_argument("--data", action="append", metavar="DS",
                   help="dataset folder; repeat as the model was trained (train --data A "
                        "--data B): the datasets are combined the same way")
    p.add_argument("--held-out", action="store_true",
                   help="score only the trials the model was tested on (the datasets must be "
                        "the ones it was trained on; the split is re-made from its card)")
    p.add_argument("--plots", help="folder for the PNGs (default: <data>/eval-<model name>)")
    p.add_argument("--json", help="also write the metrics (with --novelty: the table's rows) "
                   "to this JSON file")
    p.add_argument("--skin", help="skin geometry TOML (default: the seed's seven-taxel skin)")
    n = p.add_argument_group("novelty: the OOD flag's false alarms and detections")
    n.add_argument("--novelty", action="store_true",
                   help="print the OOD table (with --model, --data [--held-out])")
    n.add_argument("--other-skin", action="append", default=[], metavar="DS",
                   help="a dataset of another skin (repeatable)")
    n.add_argument("--offset", metavar="DS", help="a testbed dataset with the contact ≥ 3 mm off")
    n.add_argument("--beyond", metavar="DS", help="a testbed dataset with wider load ranges")
    n.add_argument("--conditions", metavar="DS",
                   help="a testbed dataset at a pressure/temperature beyond the training's")
    n.add_argument("--spread", metavar="DS",
                   help="the held-out trials of a contact-spread run (--jitter-mm 1): "
                        "false alarms on regrasps (split as the model's)")
    n.add_argument("--cost", metavar="LOG",
                   help="also time the gateway's pipeline on this log without and with "
                        "the detector (one run) and print the ratio")
    s = p.add_argument_group("skins: a generic model on unseen skins")
    s.add_argument("--skins", nargs="+", metavar="DS",
                   help="datasets of skins the --model (generic) never saw")
    s.add_argument("--short-fit", type=int, default=20, metavar="LOADS",
                   help="loads of each skin for the short fit (default %(default)s)")
    s.add_argument("--adapt", default="input,finetune",
                   help="short-fit methods, comma-separated (default %(default)s)")
    s.add_argument("--fit-data", nargs="+", metavar="DS",
                   help="one dataset per --skins skin (same order): the short fit's loads, "
                        "e.g. a `seaskin-sim testbed --design corners --loads 20` run of it, "
                        "instead of --short-fit random loads of its training trials")
    s.add_argument("--no-full", action="store_true",
                   help="skip the full per-skin calibration (a CNN per skin)")
    d = p.add_argument_group("dive: the dive accuracy benchmark")
    d.add_argument("--dive", metavar="DIR", help="a `seaskin-sim dive` folder (with reference)")
    d.add_argument("--models", metavar="MODELS",
                   help="a folder of models (one per skin, found by serial) or one model")
    d.add_argument("--config", help="gateway config (default: the demo's)")
    d.add_argument("--out", help="folder for dive_metrics.csv and dive.png (default DIR/benchmark)")


def run(args: argparse.Namespace) -> int:
    from seaskin_gateway.core.errors import SeaskinError

    if args.json and (args.dive or args.skins):
        mode = "--dive writes its figures as a table and CSV" if args.dive else \
            "--skins writes its figures as a table"
        raise SeaskinError(f"--json is for --data (with or without --novelty): {mode}")
    if args.dive:
        if not args.models:
            raise SeaskinError("--dive needs --models (a folder of models, or one model)")
        from seaskin_host.evaluation.dive import format_results, run_benchmark

        results, meta = run_benchmark(args.dive, args.models, args.out, args.config)
        print(format_results(results, meta))
        out = Path(args.out) if args.out else Path(args.dive) / "benchmark"
        print(f"wrote {out / 'dive_metrics.csv'} and {out / 'dive.png'}")
        return 0
    if not args.model:
        raise SeaskinError("give --model (with --data or --skins), or --dive with --models")
    if args.skins:
        return _skins(args)
    if not args.data:
        raise SeaskinError("--model needs --data (or --skins)")
    return _novelty(args) if args.novelty else _dataset(args)


def _label(path: str) -> str:
    """A dataset's name for tables: its folder, or the parent of a folder named ds."""
    p = Path(path)
    return p.parent.name if p.name == "ds" else p.name


def _data(args: argparse.Namespace) -> Dataset:
    """``--data`` as the model was trained on it: one dataset, or several combined."""
    from seaskin_host.dataset.store import combine_datasets, load_dataset

    return combine_datasets([load_dataset(d) for d in args.data])


def _held_out(args: argparse.Namespace) -> Dataset:
    ds = _data(args)
    if args.held_out:
        from seaskin_gateway.modelfiles import load_card

        from seaskin_host.training.split import held_out_of

        ds = held_out_of(ds, load_card(args.model)[1].training.get("split", {}))
    return ds


def _dataset(args: argparse.Namespace) -> int:
    import json

    from seaskin_host.evaluation.evaluate import evaluate_model
    from seaskin_host.evaluation.plots import plot_pred_vs_true
    from seaskin_host.training.metrics import format_scores

    ds = _held_out(args)
    ev = evaluate_model(args.model, ds, args.skin)
    data = " + ".join(args.data)
    print(f"model {ev.card.name} ({ev.card.sha256[:12]}…) on {data}: {len(ds)} rows, "
          f"{len(ds.trials)} trials")
    print(format_scores({ev.card.name: ev.scores}))
    plots = Path(args.plots) if args.plots else Path(args.data[0]) / f"eval-{ev.card.name}"
    paths = plot_pred_vs_true(ev.true, ev.pred, ev.scores, plots,
                              f"{ev.card.name} on {' + '.join(_label(d) for d in args.data)}"
                              f"{' held-out' if args.held_out else ''} "
                              f"({len(ds.trials)} trials)")
    print(f"plots: {', '.join(str(p) for p in paths)}")
    if args.json:
        Path(args.json).write_text(json.dumps({"model": ev.card.name, "data": data,
                                               **ev.scores.to_json()}, indent=2) + "\n")
    return 0


def _spread_part(training: dict[str, Any], parts: list[dict[str, Any]]) -> int | None:
    """Which of several combined datasets (their ``parts``) is a contact-spread run the
    card's detector was fitted with (``training.ood_spread``: the runs' sources)."""
    spreads = training.get("ood_spread", [])
    return next((k for k, p in enumerate(parts) if p.get("source") and p["source"] in spreads),
                None)


def _novelty(args: argparse.Namespace) -> int:
    from seaskin_host.dataset.store import load_dataset
    from seaskin_host.evaluation.novelty import (
        format_table,
        load_check,
        model_estimator,
        novelty_table,
    )

    card, check = load_check(args.model)
    held = _held_out(args)
    train = _data(args)  # the training ranges: the model's own datasets
    others = [(_label(o), load_dataset(o)) for o in args.other_skin]
    def maybe(path: str | None) -> Dataset | None:
        return load_dataset(path) if path else None

    own = [Path(d).resolve() for d in args.data]
    spread_path = args.spread
    if not spread_path:  # the card names its contact-spread run: it is not a false alarm
        k_spread = _spread_part(card.training, train.summary.get("parts", []))
        if k_spread is not None:
            spread_path = args.data[k_spread]
            print(f"--data {spread_path} is the card's contact-spread run (training."
                  "ood_spread): its held-out trials are scored as the spread, apart")
    if spread_path and Path(spread_path).resolve() in own:
        # the model was trained on its spread run too (make model): that run's held-out
        # trials in the model's own split are its regrasps never seen; the others' the
        # in-distribution false alarms, and the training ranges the calibration's
        from seaskin_host.dataset.store import TRIAL_STRIDE

        k = own.index(Path(spread_path).resolve())
        spread: Dataset | None = held.take(held.trial // TRIAL_STRIDE == k)
        held = held.take(held.trial // TRIAL_STRIDE != k)
        train = train.take(train.trial // TRIAL_STRIDE != k)
    else:
        spread = maybe(spread_path)
        if spread is not None:
            from seaskin_host.training.split import split_by_trial

            sp = card.training.get("split", {})
            spread = split_by_trial(spread, float(sp.get("test_fraction", 0.2)),
                                    float(sp.get("val_fraction", 0.1)),
                                    int(sp.get("seed", 7))).test
    rows = novelty_table(args.model, held, train.wrench, others, maybe(args.offset),
                         maybe(args.beyond), maybe(args.conditions), spread=spread,
                         estimator=model_estimator(args.model, args.skin))
    rate = card.input_stats.get("ood_rate", "not stated")
    print(f"model {card.name}: OOD threshold {check.threshold:.3g} "
          f"({type(check).__name__}; set for a false-alarm rate of {rate})")
    print(format_table(rows))
    if args.json:
        import json
        from dataclasses import asdict

        Path(args.json).write_text(json.dumps({
            "model": card.name, "threshold": check.threshold, "ood_rate": rate,
            "rows": [asdict(r) for r in rows]}, indent=2) + "\n")
    if args.cost:
        from seaskin_host.evaluation.novelty import pipeline_cost

        print(pipeline_cost(args.model, args.cost).line())
    return 0 if all(r.ok for r in rows) else 1


def _skins(args: argparse.Namespace) -> int:
    from seaskin_host.dataset.store import load_dataset
    from seaskin_host.evaluation.skins import format_rows, study, worst
    from seaskin_host.training.adapt import METHODS

    methods = [m.strip() for m in args.adapt.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        from seaskin_gateway.core.errors import SeaskinError

        raise SeaskinError(f"--adapt {','.join(bad)}: choose from {', '.join(METHODS)}")
    skins = [load_dataset(d) for d in args.skins]
    fit_sets = [load_dataset(d) for d in args.fit_data] if args.fit_data else None
    rows = study(args.model, skins, args.short_fit, methods, not args.no_full,
                 names=[_label(d) for d in args.skins], fit_sets=fit_sets)
    print(format_rows(rows))
    print(f"worst R² over skins and axes: generic {worst(rows, 'generic'):.4f} (target ≥ 0.98)"
          + "".join(f"; short fit {m} {worst(rows, f'short fit ({m},'):.4f}" for m in methods)
          + " (target ≥ 0.99)")
    return 0
