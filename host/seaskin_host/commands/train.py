"""Train the tactile CNN (and the linear and MLP baselines) on a dataset; export ONNX + card.

The split is by trial: every sample of one load is in train, validation or test, never
two of them. The CNN is exported to ONNX, checked against torch on the test set, and
written with its model card (input contract, units, sha256, metrics on the held-out
trials, the out-of-distribution detector with its threshold set for --ood-rate on the
validation trials).

Several --data (e.g. testbeds of many skins) train one model on all of them; --generic
marks it as meant for any skin of the layout. --init MODEL starts from a trained model
(usually a generic one) and fits it to this skin's few loads (--adapt).
--refit-ood fits only the card's OOD detector again on the model's own dataset (the
detector's statistics do not depend on the weights): no torch, the weights kept.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from seaskin_host.dataset.store import Dataset

NAME = "train"
HELP = "train the CNN and baselines on a dataset; write model.onnx + card.json"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from seaskin_host.training.options import ADAPT_METHODS, MAP_RIDGE, add_fit_arguments

    p.add_argument("--data", required=True, action="append",
                   help="dataset folder (seaskin-host dataset build); repeat to train on "
                        "several (e.g. testbeds of many skins)")
    p.add_argument("--out", required=True, help="model folder to write, e.g. models/NAME")
    p.add_argument("--name", help="model name in the card (default: the folder's name)")
    p.add_argument("--no-baselines", action="store_true",
                   help="skip the linear and MLP baselines")
    p.add_argument("--generic", action="store_true",
                   help="mark the model generic (trained across skins; the card says so)")
    p.add_argument("--skin-maps", action="store_true",
                   help="with several --data (each one skin): train with an input map per "
                        "skin, so the network learns one skin frame (the short fit then maps "
                        "a new skin onto it); the model written is the network alone")
    p.add_argument("--init", metavar="MODEL",
                   help="start from this model folder (e.g. models/generic-cnn) and fit it to "
                        "the data's skin: a short per-skin fit from a few loads")
    p.add_argument("--adapt", choices=ADAPT_METHODS, default="input",
                   help="with --init: input = this skin's taxels mapped onto the model's "
                        "(a 7×7 map fitted in closed form through it), linear = a linear "
                        "correction on top, finetune = every weight trained further, or "
                        "combinations (default %(default)s)")
    p.add_argument("--ridge", type=float, default=1e-3,
                   help="with --init: ridge of the linear correction (default %(default)s)")
    p.add_argument("--map-ridge", type=float, default=MAP_RIDGE,
                   help="with --init: the input map's prior toward the identity, in loads' "
                        "worth of data (default %(default)s)")
    p.add_argument("--adapt-epochs", type=int, default=60,
                   help="with --init: epochs of fine-tuning (%(default)s)")
    p.add_argument("--adapt-lr", type=float, default=3e-3,
                   help="with --init: their learning rate (default %(default)s)")
    p.add_argument("--ood-rate", type=float, default=0.01,
                   help="out-of-distribution false-alarm rate on held-out in-distribution "
                        "samples; the threshold is set for it (default %(default)s)")
    p.add_argument("--ood-spread", action="append", default=[], metavar="DS",
                   help="a testbed dataset of this skin over the gripper's contact spread "
                        "(e.g. seaskin-sim testbed --jitter-mm 1; its loads.csv gives the "
                        "contact centres): the OOD detector gets a contact model "
                        "(repeatable)")
    p.add_argument("--ood-contact-mm", type=float, default=2.0, metavar="MM",
                   help="with --ood-spread: a contact centre further off than this is out "
                        "of distribution (default %(default)s)")
    p.add_argument("--refit-ood", action="store_true",
                   help="only fit the card's OOD detector again (--out: an existing model "
                        "trained on --data), keeping its weights; no torch")
    add_fit_arguments(p)


def run(args: argparse.Namespace) -> int:
    import json
    from dataclasses import replace

    from seaskin_gateway.core.errors import SeaskinError

    from seaskin_host.dataset.store import combine_datasets, load_dataset
    from seaskin_host.training.options import train_options

    ds = combine_datasets([load_dataset(d) for d in args.data])  # user errors before torch
    if not 0 < args.ood_rate < 0.5:
        raise SeaskinError(f"--ood-rate {args.ood_rate:g}: must be in (0, 0.5)")
    if (args.ridge < 0 or args.map_ridge < 0 or args.adapt_epochs < 1
            or not args.adapt_lr > 0):
        raise SeaskinError("--ridge and --map-ridge must be >= 0, --adapt-epochs at least 1, "
                           "--adapt-lr > 0")
    if args.skin_maps and (len(args.data) < 2 or args.init):
        raise SeaskinError("--skin-maps needs several --data (one per skin) and no --init")
    spreads = tuple(load_dataset(d) for d in args.ood_spread)
    if spreads:
        from seaskin_host.training.ood import contacts_of

        for d in (ds, *spreads):
            contacts_of(d)  # their contact centres, before any training
    if not args.ood_contact_mm > 0:
        raise SeaskinError(f"--ood-contact-mm {args.ood_contact_mm:g}: must be > 0")
    if args.refit_ood:
        return _refit_ood(args, ds, spreads)
    if args.init is not None:
        from seaskin_gateway.modelfiles import load_card

        load_card(args.init)  # its weights.pt is checked when torch is loaded
    opts = train_options(args, baselines=not args.no_baselines)

    from seaskin_host.training.adapt import AdaptConfig
    from seaskin_host.training.metrics import format_scores
    from seaskin_host.training.pipeline import train_all

    opts = replace(opts, ood_rate=args.ood_rate, ood_spread=spreads,
                   ood_contact_mm=args.ood_contact_mm, generic=args.generic,
                   init=args.init,
                   skin_maps=args.skin_maps,
                   adapt=AdaptConfig(args.adapt, args.ridge, args.adapt_epochs,
                                     args.adapt_lr, args.map_ridge))
    out = Path(args.out)
    print(f"data: {len(ds)} rows, {len(ds.trials)} trials from {len(args.data)} dataset(s)"
          + (f"; starting from {args.init} ({args.adapt})" if args.init else ""))
    report = train_all(ds, out, args.name or out.resolve().name, opts, skin=args.skin)
    print(f"split by trial: {json.dumps(report.split)}")
    print(format_scores(report.scores))
    cnn = report.fits["cnn"]
    if args.init:
        print(f"short fit from {args.init}: 'init' is that model on the same test trials")
    else:
        print(f"cnn: {cnn.epochs_run} epochs (best {cnn.best_epoch}), {cnn.seconds:.1f} s")
    print(f"ONNX Runtime vs torch max |diff| {report.ort_max_diff:.2e}; OOD: "
          f"{report.card.metrics['ood_rate_on_test']:.2%} of the test samples flagged "
          f"(threshold set for {args.ood_rate:.2%} on loads it did not see, cross-fitted)")
    print(f"wrote {out / report.card.model_file}, card.json and weights.pt "
          f"(sha256 {report.card.sha256[:12]}…) in {report.seconds:.1f} s")
    return 0


#: a card's ``input_stats`` that are not the OOD detector's and a refit keeps (the skin's
#: baseline patterns: ``seaskin-host models patterns``)
KEPT_STATS = ("baseline_patterns",)


def _refit_ood(args: argparse.Namespace, ds: Dataset, spreads: tuple[Dataset, ...]) -> int:
    """The card's ``input_stats`` (the OOD detector) fitted again; weights untouched, the
    skin's baseline patterns kept."""
    from dataclasses import replace

    from seaskin_gateway.modelfiles import load_card, save_card

    from seaskin_host.evaluation.evaluate import model_wrench
    from seaskin_host.training.ood import conditions_of, refit_card_stats

    _, card = load_card(args.out)
    parts = ds.summary.get("parts")
    old = conditions_of(parts if isinstance(parts, list)
                        else [{"conditions": ds.summary.get("conditions", {})}])
    stats, rates = refit_card_stats(card.training.get("split", {}), ds, args.ood_rate, old,
                                    list(spreads), args.ood_contact_mm,
                                    model_wrench(args.out)[1])
    metrics = {k: v for k, v in card.metrics.items() if k != "ood_rate_on_spread_test"}
    training = {**card.training, "ood_spread": [d.summary.get("source", {}) for d in spreads]}
    kept = {k: card.input_stats[k] for k in KEPT_STATS if k in card.input_stats}
    save_card(replace(card, input_stats={**stats, **kept}, metrics={**metrics, **rates},
                      training=training), args.out)
    spread = (f", {rates['ood_rate_on_spread_test']:.2%} of the contact spread's"
              if "ood_rate_on_spread_test" in rates else "")
    print(f"{args.out}: OOD detector refitted ({stats['ood']['detector']}; rate "
          f"{args.ood_rate:g}); {rates['ood_rate_on_test']:.2%} of the test samples "
          f"flagged{spread}; weights kept")
    return 0
