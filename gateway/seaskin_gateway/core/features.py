"""Counts → volts → baseline-subtracted taxel volts → tactile image.

The one place features are computed. The gateway runs it per sample (or per batch),
the host tools run it over whole datasets: a model never sees data shaped differently
from what it was trained on. Everything here is vectorised over leading axes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .types import CHANNELS_PER_NODE, SkinGeometry

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FeatureMap:
    """Feature code for one skin, with its index tables decided once at construction."""

    geometry: SkinGeometry
    volts_per_count: float
    _channels: npt.NDArray[np.intp] = field(init=False, repr=False, compare=False)
    _flat_cells: npt.NDArray[np.intp] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _, cols = self.geometry.image_shape
        flat = [t.cell[0] * cols + t.cell[1] for t in self.geometry.taxels]
        object.__setattr__(self, "_channels", np.asarray(self.geometry.channels, dtype=np.intp))
        object.__setattr__(self, "_flat_cells", np.asarray(flat, dtype=np.intp))

    @property
    def n_taxels(self) -> int:
        return len(self.geometry.taxels)

    @property
    def image_shape(self) -> tuple[int, int, int]:
        """(channels, rows, cols) of one tactile image, as the CNN takes it."""
        return (1, *self.geometry.image_shape)

    def volts(self, counts: npt.ArrayLike) -> FloatArray:
        """ADC counts (..., 8) → bridge-amplifier volts (..., 8)."""
        c = np.asarray(counts)
        if c.shape[-1:] != (CHANNELS_PER_NODE,):
            raise ValueError(f"counts must end in {CHANNELS_PER_NODE} channels, got {c.shape}")
        return c.astype(np.float64) * self.volts_per_count

    def taxel_volts(self, raw_v: npt.ArrayLike) -> FloatArray:
        """Channel volts (..., 8) → taxel volts (..., n_taxels) in the skin's taxel order."""
        return np.asarray(raw_v, dtype=np.float64)[..., self._channels]

    def image(self, taxel_v: npt.ArrayLike, keep: Sequence[bool] | None = None,
              ) -> npt.NDArray[np.float32]:
        """Baseline-subtracted taxel volts (..., n_taxels) → tactile images (..., 1, H, W).

        ``keep`` zeroes the taxels marked False (the ablation study's configurations).
        """
        v = np.asarray(taxel_v, dtype=np.float32)
        if v.shape[-1:] != (self.n_taxels,):
            raise ValueError(f"taxel volts must end in {self.n_taxels} taxels, got {v.shape}")
        if keep is not None:
            v = v * np.asarray(keep, dtype=np.float32)
        rows, cols = self.geometry.image_shape
        lead = v.shape[:-1]
        out = np.zeros((*lead, rows * cols), dtype=np.float32)
        out[..., self._flat_cells] = v
        return out.reshape(*lead, 1, rows, cols)


def subtract_baseline(taxel_v: npt.ArrayLike, baseline: npt.ArrayLike) -> FloatArray:
    """Eq. 4.11: Ṽ = V − V₀, the baseline (unloaded) taxel volts subtracted."""
    return np.asarray(taxel_v, dtype=np.float64) - np.asarray(baseline, dtype=np.float64)


def feature_map(geometry: SkinGeometry, icd: object | None = None) -> FeatureMap:
    """The feature map for ``geometry`` with the ICD's volts per count."""
    from .icd import Icd, load_icd

    i = icd if isinstance(icd, Icd) else load_icd()
    return FeatureMap(geometry, i.volts_per_count)
