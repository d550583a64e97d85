"""Model inputs from datasets, through the gateway's own feature code."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.features import FeatureMap, feature_map

from ..dataset.store import Dataset


def feature_map_for(ds: Dataset, skin: str | Path | None = None) -> FeatureMap:
    """The gateway's FeatureMap for the skin the dataset was recorded with."""
    fm = feature_map(load_skin(skin))
    if fm.geometry.taxel_names != ds.taxel_names:
        raise DataError(f"the dataset's taxels {list(ds.taxel_names)} are not the skin "
                        f"{fm.geometry.name!r}'s {list(fm.geometry.taxel_names)}; pass the "
                        "skin file it was recorded with (--skin)")
    return fm


def images(fm: FeatureMap, ds: Dataset, keep: Sequence[bool] | None = None,
           ) -> npt.NDArray[np.float32]:
    """(N, 1, H, W) tactile images of the dataset's rows (taxels not kept are zero)."""
    return fm.image(ds.taxel_v, keep=keep)


def kept_taxels(ds: Dataset, keep: Sequence[bool] | None) -> npt.NDArray[np.float64]:
    """The taxel vector with the taxels not kept zeroed (for the baselines)."""
    if keep is None:
        return ds.taxel_v
    return ds.taxel_v * np.asarray(keep, dtype=np.float64)
