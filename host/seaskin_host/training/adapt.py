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
  it (Δ 7 × 7): per-taxel gains and cross-talk between taxels are what fabrication
  changes most. Fitted in closed form, by Gauss–Newton (Levenberg–Marquardt) through the
  model's Jacobian, on each load's mean (its hold samples are near-copies), with a ridge
  prior toward the identity (:func:`fit_input_map`);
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
from .options import ADAPT_METHODS, MAP_RIDGE

METHODS = ADAPT_METHODS


@dataclass(frozen=True)
class AdaptConfig:
    method: str = "input"
    ridge: float = 1e-3  # linear: relative to mean squared volts
    epochs: int = 60  # fine-tuning epochs
    lr: float = 3e-3
    map_ridge: float = MAP_RIDGE  # input: the prior toward the identity (fit_input_map)


#: The input map's offset d is shrunk this much harder than Δ (per taxel, in units of
#: the model's input scale): a baseline-subtracted skin has little offset to fit.
OFFSET_PRIOR = 10.0
MAP_ITERATIONS = 50  # Levenberg–Marquardt steps at most (it converges in ~10)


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


def _load_means(x: npt.NDArray[np.float32], y: npt.NDArray[np.floating],
                groups: npt.NDArray[np.integer] | None,
                ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Each load's mean image and wrench (rows as they are without ``groups``)."""
    xf = np.asarray(x, dtype=np.float64)
    yf = np.asarray(y, dtype=np.float64)
    if groups is None:
        return xf, yf
    ids, inv = np.unique(np.asarray(groups), return_inverse=True)
    count = np.bincount(inv, minlength=len(ids)).astype(np.float64)
    xm = np.zeros((len(ids), *xf.shape[1:]))
    np.add.at(xm, inv, xf)
    ym = np.zeros((len(ids), yf.shape[1]))
    np.add.at(ym, inv, yf)
    return (xm / count.reshape(-1, *([1] * (xf.ndim - 1))), ym / count[:, None])


def fit_input_map(model: nn.Module, x: npt.NDArray[np.float32], y: npt.NDArray[np.floating],
                  groups: npt.NDArray[np.integer] | None = None, ridge: float = MAP_RIDGE,
                  ) -> nn.Module:
    """``model`` (frozen in place: adapt passes a copy) behind this skin's input map
    (I + Δ)·v + d, fitted in closed form.

    The map is parametrised in the model's input units (u = v·s, s its per-cell input
    scale: v' = v + (A·u + b)/s), so the prior treats every taxel alike. Minimised: the
    mean over loads of the squared wrench error (each axis over the model's output
    std) + ``ridge``/n_loads · (|A|² + OFFSET_PRIOR·|b|²), by Levenberg–Marquardt on the
    Jacobian of the model at the mapped volts. Twenty loads give 80 numbers for 56
    parameters, several of them barely seen through the model: the prior keeps those
    at the identity instead of letting noise set them.
    """
    flat = x.reshape(len(x), -1)
    cells = np.flatnonzero(np.abs(flat).max(axis=0) > 0)
    out = _InputMap(model, cells, flat.shape[1])
    for p in out.base.parameters():
        p.requires_grad_(False)
    out.eval()
    xm, ym = _load_means(x, y, groups)
    n_loads, n = len(xm), len(cells)
    v = xm.reshape(n_loads, -1)[:, cells]
    scale_t = getattr(model, "in_scale", None)
    if isinstance(scale_t, torch.Tensor):
        scale = scale_t.detach().double().numpy().reshape(-1)[cells]
    else:
        std = v.std(axis=0)
        scale = 1.0 / np.where(std > 1e-12, std, 1.0)
    sigma = 1.0 / scale
    u = v * scale
    std_t = getattr(model, "out_std", None)
    out_std = (std_t.detach().double().numpy() if isinstance(std_t, torch.Tensor)
               else np.maximum(ym.std(axis=0), 1e-12))
    weights = np.concatenate([np.ones(n * n), np.full(n, OFFSET_PRIOR)])
    lam = ridge / n_loads
    x_t = torch.as_tensor(xm, dtype=torch.float32).flatten(1)
    cells_t = torch.as_tensor(cells, dtype=torch.long)

    def residuals(theta: npt.NDArray[np.float64], jac: bool,
                  ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None]:
        a, b = theta[:n * n].reshape(n, n), theta[n * n:]
        mapped = torch.as_tensor(v + (u @ a.T + b) * sigma, dtype=torch.float32)
        mapped.requires_grad_(jac)
        with torch.set_grad_enabled(jac):
            pred = model(x_t.index_copy(1, cells_t, mapped).reshape(xm.shape))
        r = (pred.detach().double().numpy() - ym) / out_std
        if not jac:
            return r, None
        rows = [torch.autograd.grad(pred[:, k].sum(), mapped, retain_graph=k < 3)[0]
                for k in range(pred.shape[1])]
        jv = torch.stack(rows, 1).double().numpy() * (sigma / out_std[:, None])[None]
        ja = (jv[:, :, :, None] * u[:, None, None, :]).reshape(n_loads, -1, n * n)
        return r, np.concatenate([ja, jv], axis=2).reshape(-1, n * n + n)

    def objective(theta: npt.NDArray[np.float64], r: npt.NDArray[np.float64]) -> float:
        return float((r ** 2).sum() / n_loads + lam * (weights * theta ** 2).sum())

    theta = np.zeros(n * n + n)
    r, j = residuals(theta, True)
    cost, damping = objective(theta, r), 1e-3
    for _ in range(MAP_ITERATIONS):
        assert j is not None
        h = j.T @ j / n_loads + lam * np.diag(weights)
        g = j.T @ r.reshape(-1) / n_loads + lam * weights * theta
        for _ in range(10):  # raise the damping until a step lowers the cost
            step = np.linalg.solve(h + damping * np.diag(np.diag(h) + 1e-12), -g)
            r_new, _ = residuals(theta + step, False)
            new = objective(theta + step, r_new)
            if new < cost:
                break
            damping *= 10.0
        else:
            break
        gain = (cost - new) / max(cost, 1e-300)
        theta, cost, damping = theta + step, new, max(damping / 3.0, 1e-9)
        r, j = residuals(theta, True)
        if gain < 1e-9:
            break
    a, b = theta[:n * n].reshape(n, n), theta[n * n:]
    with torch.no_grad():  # v' = v + Δ·v + d with Δ = diag(σ)·A·diag(s), d = σ·b
        out.delta.copy_(torch.as_tensor(sigma[:, None] * a * scale[None, :]))
        out.offset.copy_(torch.as_tensor(sigma * b))
    return out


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
          cfg: AdaptConfig, fit_cfg: FitConfig,
          groups: npt.NDArray[np.integer] | None = None) -> tuple[nn.Module, FitResult | None]:
    """A copy of ``model`` fitted to one skin's (images, wrenches); ``model`` is unchanged.
    ``groups``: each row's load (trial id); the input map is fitted on the loads' means."""
    if cfg.method not in METHODS:
        raise ValueError(f"method {cfg.method!r}: choose one of {', '.join(METHODS)}")
    out = copy.deepcopy(model)
    if cfg.method in ("linear", "both"):
        out = linear_correction(out, x, y, cfg.ridge)
    result = None
    if cfg.method.startswith("input"):
        out = fit_input_map(out, x, y, groups, cfg.map_ridge)
    if cfg.method == "input+linear":
        out = linear_correction(out, x, y, cfg.ridge)
    if cfg.method in ("finetune", "both"):
        result = fit(out, x, y, x, y, replace(fit_cfg, epochs=cfg.epochs, lr=cfg.lr,
                                              patience=cfg.epochs, rows_per_epoch=0,
                                              schedule="cosine", label="short fit"))
    out.eval()
    return out, result
