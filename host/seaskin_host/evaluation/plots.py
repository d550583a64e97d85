"""Predicted-vs-true PNGs, one per axis and one with all four."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.modelcard import OUTPUT_AXES

from ..training.metrics import Scores

_LABEL = {"fx": "fx [N]", "fy": "fy [N]", "fz": "fz [N]", "tz": "τz [N·mm]"}
_SCALE = {"fx": 1.0, "fy": 1.0, "fz": 1.0, "tz": 1000.0}


def _panel(ax: object, axis: str, true: npt.NDArray[np.float64],
           pred: npt.NDArray[np.float64], scores: Scores) -> None:
    k = _SCALE[axis]
    t, p = true * k, pred * k
    lo, hi = float(min(t.min(), p.min())), float(max(t.max(), p.max()))
    ax.plot([lo, hi], [lo, hi], color="0.4", lw=1, ls="--", label="ideal")  # type: ignore[attr-defined]
    ax.scatter(t, p, s=3, alpha=0.35, color="tab:blue", rasterized=True)  # type: ignore[attr-defined]
    r2 = scores.r2[axis]
    rmse = scores.rmse[axis] * k
    unit = "N·mm" if axis == "tz" else "N"
    ax.set_title(f"{axis}: R² = {r2:.4f}, RMSE = {rmse:.3g} {unit}", fontsize=10)  # type: ignore[attr-defined]
    ax.set_xlabel("reference " + _LABEL[axis])  # type: ignore[attr-defined]
    ax.set_ylabel("predicted " + _LABEL[axis])  # type: ignore[attr-defined]
    ax.set_aspect("equal", adjustable="datalim")  # type: ignore[attr-defined]
    ax.grid(alpha=0.3)  # type: ignore[attr-defined]


def plot_pred_vs_true(true: npt.NDArray[np.float64], pred: npt.NDArray[np.float64],
                      scores: Scores, out: str | Path, title: str,
                      prefix: str = "pred_vs_true") -> list[Path]:
    """Write ``{prefix}_{axis}.png`` per axis and ``{prefix}.png`` (2 × 2); returns paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    def save(fig: object, name: str) -> Path:
        fig.suptitle(title, fontsize=9)  # type: ignore[attr-defined]
        fig.tight_layout()  # type: ignore[attr-defined]
        path = out / name
        fig.savefig(path)  # type: ignore[attr-defined]
        plt.close(fig)  # type: ignore[arg-type]
        return path

    paths = []
    for i, axis in enumerate(OUTPUT_AXES):
        fig, ax = plt.subplots(figsize=(4.5, 4.5), dpi=110)
        _panel(ax, axis, true[:, i], pred[:, i], scores)
        paths.append(save(fig, f"{prefix}_{axis}.png"))
    fig, axes = plt.subplots(2, 2, figsize=(8.5, 8.5), dpi=100)
    for i, (axis, ax) in enumerate(zip(OUTPUT_AXES, axes.flat, strict=True)):
        _panel(ax, axis, true[:, i], pred[:, i], scores)
    paths.append(save(fig, f"{prefix}.png"))
    return paths
