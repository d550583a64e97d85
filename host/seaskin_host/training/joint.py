"""A generic CNN trained across skins in one skin frame: each training skin gets its own
input map (I + Δₛ)·v + dₛ onto the shared network, fitted with it.

Trained on many skins as they are, a network learns a blur of them (a sample does not
say which skin it came from). With a map per skin the network learns one sharp inverse
in the frame of the average skin (the maps are centred: Σₛ Δₛ = 0, Σₛ dₛ = 0), and the
maps absorb what fabrication changes most (per-taxel gains, taxels mixing). The model
exported is the network alone (Δ = 0: the average skin); the short fit of a new skin
(:mod:`.adapt`, ``input``) fits that skin's map.

The skin index rides along as a second image channel during training, so the one
training loop (:func:`.fit.fit`) serves unchanged.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from ..dataset.store import TRIAL_STRIDE, Dataset


def skin_index(ds: Dataset) -> npt.NDArray[np.int64]:
    """Which combined dataset (skin) each row came from: its trial id's stride block."""
    return np.asarray(ds.trial // TRIAL_STRIDE, dtype=np.int64)


def with_skin(images: npt.NDArray[np.float32], skin: npt.NDArray[np.int64],
              ) -> npt.NDArray[np.float32]:
    """(N, 2, H, W): the image and a channel holding the row's skin index."""
    idx = np.broadcast_to(skin.astype(np.float32)[:, None, None, None], images.shape)
    return np.concatenate([images, idx], axis=1)


class SkinMaps(nn.Module):
    """base((I + Δₛ)·v + dₛ) on the taxel cells, s from the input's second channel."""

    def __init__(self, base: nn.Module, cells: npt.NDArray[np.intp], n_skins: int) -> None:
        super().__init__()
        self.base = base
        self.register_buffer("cells", torch.as_tensor(cells, dtype=torch.long))
        n = len(cells)
        self.delta = nn.Parameter(torch.zeros(n_skins, n, n))
        self.offset = nn.Parameter(torch.zeros(n_skins, n))

    cells: torch.Tensor

    @property
    def out_std(self) -> torch.Tensor:  # the loss's axis weights (see fit)
        return self.base.out_std  # type: ignore[return-value]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        img = x[:, :1]
        s = x[:, 1, 0, 0].long()
        delta = self.delta - self.delta.mean(dim=0, keepdim=True)
        offset = self.offset - self.offset.mean(dim=0, keepdim=True)
        flat = img.flatten(1)
        v = flat[:, self.cells]
        mapped = v + torch.bmm(delta[s], v.unsqueeze(2)).squeeze(2) + offset[s]
        return self.base(flat.index_copy(1, self.cells, mapped).reshape(img.shape))


def taxel_cells(images: npt.NDArray[np.float32]) -> npt.NDArray[np.intp]:
    """Flat indices of the image cells that hold a taxel (the others are always 0)."""
    flat = images.reshape(len(images), -1)
    return np.flatnonzero(np.abs(flat).max(axis=0) > 0)
