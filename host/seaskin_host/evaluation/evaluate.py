"""Score an exported model (ONNX + card) on any dataset, run by the gateway's own
:class:`~seaskin_gateway.core.estimate.Estimator` (card, sha256 and I/O checks included)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.features import feature_map
from seaskin_gateway.core.modelcard import ModelCard
from seaskin_gateway.onnx_session import open_estimator

from ..dataset.store import Dataset
from ..training.metrics import Scores, score


@dataclass(frozen=True)
class Evaluation:
    card: ModelCard
    scores: Scores
    pred: npt.NDArray[np.float64]
    true: npt.NDArray[np.float64]


def model_wrench(model: str | Path, skin: str | Path | None = None,
                 ) -> tuple[ModelCard, Callable[[npt.NDArray[np.float64]],
                                                npt.NDArray[np.float64]]]:
    """The model loaded as the gateway does (card, sha256 and I/O checked) and Ṽ → its
    wrench estimate through the skin's tactile image."""
    geometry = load_skin(skin)
    est = open_estimator(model, [geometry], batch=4096)
    fm = feature_map(geometry)
    return est.card, lambda taxel_v: np.asarray(est.run(fm.image(taxel_v)))


def evaluate_model(model: str | Path, ds: Dataset, skin: str | Path | None = None,
                   ) -> Evaluation:
    """Load the model as the gateway does, predict every row, score it."""
    card, wrench = model_wrench(model, skin)
    if card.taxel_names != ds.taxel_names:
        raise DataError(f"the dataset's taxels {list(ds.taxel_names)} are not the model's "
                        f"{list(card.taxel_names)}")
    pred = wrench(ds.taxel_v)
    return Evaluation(card, score(ds.wrench, pred), pred, ds.wrench)
