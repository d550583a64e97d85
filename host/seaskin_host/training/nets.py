"""The networks: the three-layer tactile CNN (§4.5.4) and the MLP baseline.

Both carry their own input and output scaling as buffers, so the exported ONNX model
takes baseline-subtracted volts and returns N and N·m: the gateway feeds raw features
and nothing about normalisation can drift between training and deployment.

The CNN's input scale is per image cell and multiplicative only (no mean shift), so an
empty cell, or a taxel zeroed by the ablation study, stays exactly zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch
from torch import nn


@dataclass(frozen=True)
class CnnShape:
    """Channels of the three convolutions and width of the dense head."""

    conv: tuple[int, int, int] = (16, 32, 32)
    dense: int = 64
    # SiLU and the linear skip: on 1000 simulated loads, fx R² 0.9910 against 0.9887
    # for ReLU without the skip (same split, epochs and seed)
    activation: str = "silu"  # or "relu"
    linear_skip: bool = True  # add a linear map of the image to the output


def _scales(x: npt.NDArray[np.floating], axis: tuple[int, ...]) -> npt.NDArray[np.float32]:
    s = np.asarray(x, dtype=np.float64).std(axis=axis)
    return np.where(s > 1e-12, 1.0 / np.maximum(s, 1e-12), 1.0).astype(np.float32)


class _WithSkip(nn.Module):
    """body(x) + a linear map of x: the linear calibration as a path of its own, so the
    convolutions learn only the nonlinear remainder."""

    def __init__(self, body: nn.Module, n_in: int, n_out: int) -> None:
        super().__init__()
        self.body = body
        self.skip = nn.Sequential(nn.Flatten(), nn.Linear(n_in, n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.skip(x)


class _Scaled(nn.Module):
    """Input × in_scale → body → × out_std + out_mean."""

    def __init__(self, body: nn.Module, in_scale: npt.NDArray[np.float32],
                 out_mean: npt.NDArray[np.floating], out_std: npt.NDArray[np.floating]) -> None:
        super().__init__()
        self.body = body
        self.register_buffer("in_scale", torch.as_tensor(in_scale, dtype=torch.float32))
        self.register_buffer("out_mean", torch.as_tensor(out_mean, dtype=torch.float32))
        self.register_buffer("out_std", torch.as_tensor(out_std, dtype=torch.float32))

    in_scale: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x * self.in_scale) * self.out_std + self.out_mean


def output_stats(y: npt.NDArray[np.floating]) -> tuple[npt.NDArray[np.float64],
                                                        npt.NDArray[np.float64]]:
    mean = np.asarray(y, dtype=np.float64).mean(axis=0)
    std = np.asarray(y, dtype=np.float64).std(axis=0)
    return mean, np.where(std > 1e-12, std, 1.0)


def tactile_cnn(images: npt.NDArray[np.float32], wrench: npt.NDArray[np.floating],
                shape: CnnShape = CnnShape()) -> nn.Module:
    """The CNN for (N, 1, H, W) images, its scaling fitted to the training arrays."""
    _, c, h, w = images.shape
    a, b, d = shape.conv
    act: type[nn.Module] = nn.SiLU if shape.activation == "silu" else nn.ReLU
    body: nn.Module = nn.Sequential(
        nn.Conv2d(c, a, 3, padding=1), act(),
        nn.Conv2d(a, b, 3, padding=1), act(),
        nn.Conv2d(b, d, 3, padding=1), act(),
        nn.Flatten(),
        nn.Linear(d * h * w, shape.dense), act(),
        nn.Linear(shape.dense, wrench.shape[1]),
    )
    if shape.linear_skip:
        body = _WithSkip(body, c * h * w, wrench.shape[1])
    in_scale = _scales(images, axis=(0,))[None]  # (1, C, H, W)
    mean, std = output_stats(wrench)
    return _Scaled(body, in_scale, mean, std)


def taxel_mlp(taxel_v: npt.NDArray[np.floating], wrench: npt.NDArray[np.floating],
              hidden: int = 64) -> nn.Module:
    """The MLP baseline on the (N, n_taxels) taxel vector."""
    body = nn.Sequential(nn.Linear(taxel_v.shape[1], hidden), nn.ReLU(),
                         nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, wrench.shape[1]))
    mean, std = output_stats(wrench)
    return _Scaled(body, _scales(taxel_v, axis=(0,))[None], mean, std)
