"""Score an exported model (ONNX + card) on any dataset, as the gateway would run it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.features import feature_map
from seaskin_gateway.core.geometry import load_skin
from seaskin_gateway.core.modelcard import ModelCard, load_card

from ..dataset.store import Dataset
from ..training.export import ort_predict
from ..training.metrics import Scores, score


@dataclass(frozen=True)
class Evaluation:
    card: ModelCard
    scores: Scores
    pred: npt.NDArray[np.float64]
    true: npt.NDArray[np.float64]


def evaluate_model(model: str | Path, ds: Dataset, skin: str | Path | None = None,
                   ) -> Evaluation:
    """Load the model through its card (sha256 checked), predict every row, score it."""
    model_file, card = load_card(model)
    geometry = load_skin(skin)
    card.check_geometry(geometry, str(model))
    if card.taxel_names != ds.taxel_names:
        raise DataError(f"the dataset's taxels {list(ds.taxel_names)} are not the model's "
                        f"{list(card.taxel_names)}")
    fm = feature_map(geometry)
    pred = ort_predict(model_file, fm.image(ds.taxel_v))
    return Evaluation(card, score(ds.wrench, pred), pred, ds.wrench)
