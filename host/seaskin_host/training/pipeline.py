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
from torch import nn

from ..dataset.store import Dataset
from .export import check_ort_matches_torch, onnx_bytes, write_model
from .fit import FitConfig, FitResult, fit, predict
from .inputs import feature_map_for, images, kept_taxels
from .linear import fit_linear
from .metrics import Scores, score
from .nets import CnnShape, tactile_cnn, taxel_mlp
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
    model = tactile_cnn(x_tr, split.train.wrench, opts.cnn)
    result = fit(model, x_tr, split.train.wrench, images(fm, split.val, keep), split.val.wrench,
                 replace(opts.fit, label=opts.fit.label or "cnn"))
    pred = predict(model, images(fm, split.test, keep))
    return TrainedCnn(model, score(split.test.wrench, pred), result, pred)


def train_baselines(split: Split, opts: TrainOptions, keep: Sequence[bool] | None = None,
                    ) -> tuple[dict[str, Scores], dict[str, FitResult]]:
    """Linear calibration matrix and MLP on the taxel vector, scored on the test trials."""
    v_tr, v_val, v_te = (kept_taxels(d, keep) for d in (split.train, split.val, split.test))
    lin = fit_linear(v_tr, split.train.wrench)
    mlp = taxel_mlp(v_tr, split.train.wrench)
    res = fit(mlp, v_tr, split.train.wrench, v_val, split.val.wrench,
              replace(opts.fit, label="mlp"))
    return ({"linear": score(split.test.wrench, lin.predict(v_te)),
             "mlp": score(split.test.wrench, predict(mlp, v_te))}, {"mlp": res})


def train_all(ds: Dataset, out: str | Path, name: str, opts: TrainOptions = TrainOptions(),
              skin: str | Path | None = None) -> TrainReport:
    """The `seaskin-host train` workflow: split by trial, fit, check, export, card."""
    start = time.perf_counter()
    fm = feature_map_for(ds, skin)
    split = split_by_trial(ds, opts.test, opts.val, opts.split_seed)
    log.info("split by trial: %s", split.describe())
    cnn = train_cnn(split, fm, replace(opts, fit=replace(opts.fit, label="cnn")))
    scores = {"cnn": cnn.scores}
    fits = {"cnn": cnn.fit}
    if opts.baselines:
        b_scores, b_fits = train_baselines(split, opts)
        scores.update(b_scores)
        fits.update(b_fits)
    x_test = images(fm, split.test)
    blob = onnx_bytes(cnn.model, x_test)
    diff = check_ort_matches_torch(blob, cnn.model, x_test)
    seconds = time.perf_counter() - start
    training: dict[str, Any] = {
        "dataset": ds.summary.get("source", {}),
        "conditions": ds.summary.get("conditions", {}),
        "split": {"by": "trial", "seed": opts.split_seed, "test_fraction": opts.test,
                  "val_fraction": opts.val, **split.describe()},
        "fit": {"seed": opts.fit.seed, "epochs_max": opts.fit.epochs,
                "batch_size": opts.fit.batch_size, "lr": opts.fit.lr,
                "patience": opts.fit.patience, "rows_per_epoch": opts.fit.rows_per_epoch,
                "torch_threads": opts.fit.threads, "schedule": opts.fit.schedule,
                "weight_decay": opts.fit.weight_decay, **cnn.fit.to_json()},
        "architecture": {"conv_channels": list(opts.cnn.conv), "kernel": 3,
                         "dense": opts.cnn.dense, "activation": opts.cnn.activation,
                         "linear_skip": opts.cnn.linear_skip,
                         "scaling": "in: x * per-cell 1/std; out: * std + mean (in model)"},
        "seconds": round(seconds, 1),
        "ort_vs_torch_max_abs_diff": diff,
    }
    metrics: dict[str, Any] = {"held_out": "test trials (never seen in training)",
                               **cnn.scores.to_json()}
    if opts.baselines:
        metrics["baselines"] = {k: v.to_json() for k, v in scores.items() if k != "cnn"}
    card = write_model(out, name, blob, fm.geometry, split.train.taxel_v, training, metrics)
    return TrainReport(card, scores, split.describe(), fits, diff, seconds)
