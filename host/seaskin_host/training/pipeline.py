"""Train the CNN and the two baselines on one split, export the CNN with its card."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.features import FeatureMap
from seaskin_gateway.core.modelcard import ModelCard
from seaskin_gateway.modelfiles import load_card
from torch import nn

from ..dataset.store import Dataset
from .adapt import AdaptConfig, adapt
from .export import (
    check_ort_matches_torch,
    load_torch,
    onnx_bytes,
    ort_predict,
    save_torch,
    write_model,
)
from .fit import FitConfig, FitResult, fit, predict, seed_everything
from .inputs import feature_map_for, images, kept_taxels
from .joint import SkinMaps, skin_index, taxel_cells, with_skin
from .linear import fit_linear
from .metrics import Scores, score
from .nets import CnnShape, tactile_cnn, taxel_mlp
from .ood import DEFAULT_RATE, conditions_of, detector_for
from .split import Split, split_by_trial

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainOptions:
    fit: FitConfig = field(default_factory=FitConfig)
    cnn: CnnShape = field(default_factory=CnnShape)
    test: float = 0.2
    val: float = 0.1
    split_seed: int = 7
    baselines: bool = True
    ood_rate: float = DEFAULT_RATE  # false alarms on held-out in-distribution samples
    generic: bool = False  # trained across skins, for any skin of this layout
    init: str | Path | None = None  # a model folder to start from (a short per-skin fit)
    skin_maps: bool = False  # across skins: an input map per dataset, one skin frame
    adapt: AdaptConfig = field(default_factory=AdaptConfig)
    ood_spread: tuple[Dataset, ...] = ()  # testbed runs over the gripper's contact spread
    ood_contact_mm: float = 2.0  # with them: a contact further off is out of distribution


@dataclass(frozen=True)
class TrainedCnn:
    model: nn.Module
    scores: Scores  # on the test trials
    fit: FitResult
    test_pred: npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrainReport:
    card: ModelCard
    scores: dict[str, Scores]  # "cnn", "linear", "mlp" on the test trials
    split: dict[str, int]
    fits: dict[str, FitResult]
    ort_max_diff: float
    seconds: float


def train_cnn(split: Split, fm: FeatureMap, opts: TrainOptions,
              keep: Sequence[bool] | None = None) -> TrainedCnn:
    x_tr = images(fm, split.train, keep)
    seed_everything(opts.fit.seed)  # the initial weights too: fit() seeds only after them
    model = tactile_cnn(x_tr, split.train.wrench, opts.cnn)
    x_val = images(fm, split.val, keep)
    label = replace(opts.fit, label=opts.fit.label or "cnn")
    if opts.skin_maps:  # one skin frame: a map per training skin, the network shared
        skins = int(skin_index(split.train).max()) + 1
        joint = SkinMaps(model, taxel_cells(x_tr), skins)
        result = fit(joint, with_skin(x_tr, skin_index(split.train)), split.train.wrench,
                     with_skin(x_val, skin_index(split.val)), split.val.wrench, label)
    else:
        result = fit(model, x_tr, split.train.wrench, x_val, split.val.wrench, label)
    pred = predict(model, images(fm, split.test, keep))
    return TrainedCnn(model, score(split.test.wrench, pred), result, pred)


def train_baselines(split: Split, opts: TrainOptions, keep: Sequence[bool] | None = None,
                    ) -> tuple[dict[str, Scores], dict[str, FitResult]]:
    """Linear calibration matrix and MLP on the taxel vector, scored on the test trials."""
    v_tr, v_val, v_te = (kept_taxels(d, keep) for d in (split.train, split.val, split.test))
    lin = fit_linear(v_tr, split.train.wrench)
    seed_everything(opts.fit.seed)
    mlp = taxel_mlp(v_tr, split.train.wrench)
    res = fit(mlp, v_tr, split.train.wrench, v_val, split.val.wrench,
              replace(opts.fit, label="mlp"))
    return ({"linear": score(split.test.wrench, lin.predict(v_te)),
             "mlp": score(split.test.wrench, predict(mlp, v_te))}, {"mlp": res})


def _fit_json(cfg: FitConfig, result: FitResult | None) -> dict[str, Any]:
    return {"seed": cfg.seed, "epochs_max": cfg.epochs, "batch_size": cfg.batch_size,
            "lr": cfg.lr, "patience": cfg.patience, "rows_per_epoch": cfg.rows_per_epoch,
            "torch_threads": cfg.threads, "schedule": cfg.schedule,
            "weight_decay": cfg.weight_decay, **(result.to_json() if result else {})}


def _datasets_json(ds: Dataset) -> list[dict[str, Any]]:
    parts = ds.summary.get("parts")
    if isinstance(parts, list):
        return parts
    return [{"source": ds.summary.get("source", {}),
             "conditions": ds.summary.get("conditions", {}), "rows": len(ds),
             "trials": len(ds.trials)}]


def short_fit(split: Split, fm: FeatureMap, init: str | Path, opts: TrainOptions,
              ) -> tuple[TrainedCnn, Scores, ModelCard]:
    """The model in folder ``init`` fitted to this skin's train + validation trials;
    also returns the init model's scores on the same test trials, and its card."""
    base, _ = load_torch(init)
    _, init_card = load_card(init)
    parts = [d for d in (split.train, split.val) if len(d)]
    x = np.concatenate([images(fm, d) for d in parts])
    y = np.concatenate([d.wrench for d in parts])
    trials = np.concatenate([d.trial for d in parts])
    model, result = adapt(base, x, y, opts.adapt, opts.fit, trials)
    x_test = images(fm, split.test)
    pred = predict(model, x_test)
    before = score(split.test.wrench, predict(base, x_test))
    res = result or FitResult(0, 0, float("nan"), 0.0, (), ())
    return TrainedCnn(model, score(split.test.wrench, pred), res, pred), before, init_card


def train_all(ds: Dataset, out: str | Path, name: str, opts: TrainOptions = TrainOptions(),
              skin: str | Path | None = None) -> TrainReport:
    """The `seaskin-host train` workflow: split by trial, fit (from scratch, or from
    ``opts.init``), check, export, card (with the OOD detector set for ``opts.ood_rate``)."""
    start = time.perf_counter()
    fm = feature_map_for(ds, skin)
    split = split_by_trial(ds, opts.test, opts.val, opts.split_seed)
    log.info("split by trial: %s", split.describe())
    init_json: dict[str, Any] | None = None
    conditions = conditions_of(_datasets_json(ds))
    if opts.init is not None:
        cnn, before, init_card = short_fit(split, fm, opts.init, opts)
        init_json = {"model": init_card.name, "sha256": init_card.sha256,
                     "generic": bool(init_card.training.get("generic", False)),
                     "method": opts.adapt.method, "ridge": opts.adapt.ridge,
                     "epochs": opts.adapt.epochs, "lr": opts.adapt.lr,
                     "map_ridge": opts.adapt.map_ridge,
                     "before_on_test": before.to_json()}
        cond = (init_card.input_stats.get("ood") or {}).get("conditions") or {}
        for key, (lo, hi) in cond.items():
            mine = conditions.get(key, [lo, hi])
            conditions[key] = [min(lo, mine[0]), max(hi, mine[1])]
    else:
        cnn = train_cnn(split, fm, replace(opts, fit=replace(opts.fit, label="cnn")))
    scores = {"cnn": cnn.scores}
    if init_json is not None:
        scores["init"] = before
    fits = {"cnn": cnn.fit}
    if opts.baselines:
        b_scores, b_fits = train_baselines(split, opts)
        scores.update(b_scores)
        fits.update(b_fits)
    x_test = images(fm, split.test)
    blob = onnx_bytes(cnn.model, x_test)
    diff = check_ort_matches_torch(blob, cnn.model, x_test)
    fitted = [d for d in (split.train, split.val) if len(d)]
    stats, ood_rates = detector_for(fitted, split.test, list(opts.ood_spread),
                                    {"seed": opts.split_seed, "test_fraction": opts.test,
                                     "val_fraction": opts.val}, opts.ood_rate, conditions,
                                    opts.ood_contact_mm,
                                    lambda v: ort_predict(blob, fm.image(v)))
    seconds = time.perf_counter() - start
    datasets = _datasets_json(ds)
    training: dict[str, Any] = {
        "dataset": datasets[0]["source"] if len(datasets) == 1 else {},
        "conditions": ds.summary.get("conditions", {}),
        "datasets": datasets,
        "generic": opts.generic,
        "skin_maps": opts.skin_maps,
        "load_ranges": _load_ranges(np.concatenate([d.wrench for d in fitted])),
        "split": {"by": "trial", "seed": opts.split_seed, "test_fraction": opts.test,
                  "val_fraction": opts.val, **split.describe()},
        "fit": _fit_json(opts.fit, cnn.fit if init_json is None else None),
        "architecture": {"conv_channels": list(opts.cnn.conv), "kernel": 3,
                         "dense": opts.cnn.dense, "activation": opts.cnn.activation,
                         "linear_skip": opts.cnn.linear_skip,
                         "scaling": "in: x * per-cell 1/std; out: * std + mean (in model)"},
        "seconds": round(seconds, 1),
        "ort_vs_torch_max_abs_diff": diff,
    }
    if init_json is not None:
        training["init"] = init_json
    if opts.ood_spread:
        training["ood_spread"] = [d.summary.get("source", {}) for d in opts.ood_spread]
    metrics: dict[str, Any] = {"held_out": "test trials (never seen in training)",
                               **cnn.scores.to_json(), **ood_rates}
    if opts.baselines:
        metrics["baselines"] = {k: v.to_json() for k, v in scores.items()
                                if k not in ("cnn", "init")}
    card = write_model(out, name, blob, fm.geometry, stats, training, metrics)
    save_torch(cnn.model, opts.cnn, (1, *fm.geometry.image_shape), out)
    return TrainReport(card, scores, split.describe(), fits, diff, seconds)


def _load_ranges(wrench: npt.NDArray[np.float64]) -> dict[str, list[float]]:
    """Per axis [min, max] of the loads a model was fitted on (N, N·m)."""
    return {a: [float(wrench[:, i].min()), float(wrench[:, i].max())]
            for i, a in enumerate(("fx", "fy", "fz", "tz"))}
