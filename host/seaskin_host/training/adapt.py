"""A short per-skin fit that starts from a trained model (usually the generic one).

Every fabricated skin differs a little (taxel gains, angles, positions, cross-talk:
§4.6.1.1), so a model trained across many skins leaves each skin a small, mostly linear
error. With a few testbed loads of the skin itself that error can be fitted:

* ``linear``: a per-skin linear correction on top, wrench = generic(v) + G·v + e, with G
  and e by ridge least squares on the generic model's residuals (closed form, no
  iterations; ``ridge`` is relative to the taxel volts' energy);
* ``finetune``: every weight trained further at a small learning rate for a fixed number
  of epochs (no early stopping: a few loads leave nothing to validate on);
* ``both``: the linear correction, then fine-tuning of the whole;
* ``input``: the model frozen, this skin's taxel volts mapped by (I + Δ)·v + d before
  it (Δ 7 × 7, fitted by gradient for ``epochs``): per-taxel gains and cross-talk
  between taxels are what fabrication changes most;
* ``input+linear``: the input map, then the linear correction on top.

The result is one torch module (the correction is a layer of it), exported like any other.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from .fit import FitConfig, FitResult, fit, predict
from .options import ADAPT_METHODS

METHODS = ADAPT_METHODS


@dataclass(frozen=True)
class AdaptConfig:
    method: str = "input"
    ridge: float = 1e-3  # linear: relative to mean squared volts; input: weight decay of Δ
    epochs: int = 60  # fine-tuning / input-map epochs
    lr: float = 3e-3


class _Corrected(nn.Module):
    """base(x) + a linear map of the image (the per-skin correction)."""

    def __init__(self, base: nn.Module, weight: npt.NDArray[np.float64],
                 bias: npt.NDArray[np.float64]) -> None:
        super().__init__()
        self.base = base
        self.correction = nn.Linear(weight.shape[1], weight.shape[0])
        with torch.no_grad():
            self.correction.weight.copy_(torch.as_tensor(weight, dtype=torch.float32))
            self.correction.bias.copy_(torch.as_tensor(bias, dtype=torch.float32))

    @property
    def out_std(self) -> torch.Tensor:  # the loss's axis weights (see fit)
        return self.base.out_std  # type: ignore[return-value]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.base(x) + self.correction(x.flatten(1))


class _InputMap(nn.Module):
    """base((I + Δ)·v) on the taxel cells: this skin's taxel volts mapped to what the
    base model expects (gains, cross-talk between taxels)."""

    def __init__(self, base: nn.Module, cells: npt.NDArray[np.intp], n_flat: int) -> None:
        super().__init__()
        self.base = base
        self.register_buffer("cells", torch.as_tensor(cells, dtype=torch.long))
        self.delta = nn.Parameter(torch.zeros(len(cells), len(cells)))
        self.offset = nn.Parameter(torch.zeros(len(cells)))
        self.n_flat = n_flat

    cells: torch.Tensor

    @property
    def out_std(self) -> torch.Tensor:
        return self.base.out_std  # type: ignore[return-value]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        flat = x.flatten(1)
        v = flat[:, self.cells]
        mapped = flat.index_copy(1, self.cells, v + v @ self.delta.T + self.offset)
        return self.base(mapped.reshape(x.shape))


def linear_correction(model: nn.Module, x: npt.NDArray[np.float32],
                      y: npt.NDArray[np.floating], ridge: float) -> nn.Module:
    """``model`` plus G·image + e fitted by ridge least squares to its residuals on (x, y)."""
    flat = x.reshape(len(x), -1).astype(np.float64)
    used = np.flatnonzero(np.abs(flat).max(axis=0) > 0)  # taxel cells; the rest stay 0
    v = flat[:, used]
    resid = np.asarray(y, dtype=np.float64) - predict(model, x)
    a = np.hstack([v, np.ones((len(v), 1))])
    lam = ridge * float(np.mean(v ** 2)) * len(v)
    reg = np.eye(a.shape[1]) * lam
    reg[-1, -1] = 0.0  # the offset is not shrunk
    coef = np.linalg.solve(a.T @ a + reg, a.T @ resid)  # (n_used + 1, 4)
    weight = np.zeros((resid.shape[1], flat.shape[1]))
    weight[:, used] = coef[:-1].T
    return _Corrected(copy.deepcopy(model), weight, coef[-1])


def adapt(model: nn.Module, x: npt.NDArray[np.float32], y: npt.NDArray[np.floating],
          cfg: AdaptConfig, fit_cfg: FitConfig) -> tuple[nn.Module, FitResult | None]:
    """A copy of ``model`` fitted to one skin's (images, wrenches); ``model`` is unchanged."""
    if cfg.method not in METHODS:
        raise ValueError(f"method {cfg.method!r}: choose one of {', '.join(METHODS)}")
    out = copy.deepcopy(model)
    if cfg.method in ("linear", "both"):
        out = linear_correction(out, x, y, cfg.ridge)
    result = None
    if cfg.method.startswith("input"):
        for p in out.parameters():
            p.requires_grad_(False)
        flat = x.reshape(len(x), -1)
        cells = np.flatnonzero(np.abs(flat).max(axis=0) > 0)
        out = _InputMap(out, cells, flat.shape[1])
        result = fit(out, x, y, x, y, replace(fit_cfg, epochs=cfg.epochs, lr=cfg.lr,
                                              patience=cfg.epochs, rows_per_epoch=0,
                                              weight_decay=cfg.ridge, schedule="cosine",
                                              label="short fit"))
    if cfg.method == "input+linear":
        out = linear_correction(out, x, y, cfg.ridge)
    if cfg.method in ("finetune", "both"):
        result = fit(out, x, y, x, y, replace(fit_cfg, epochs=cfg.epochs, lr=cfg.lr,
                                              patience=cfg.epochs, rows_per_epoch=0,
                                              schedule="cosine", label="short fit"))
    out.eval()
    return out, result
