"""R² and RMSE per output axis."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.modelcard import OUTPUT_AXES, OUTPUT_UNITS


@dataclass(frozen=True)
class AxisScore:
    axis: str
    unit: str
    r2: float
    rmse: float


@dataclass(frozen=True)
class Scores:
    axes: tuple[AxisScore, ...]
    rows: int

    @property
    def r2(self) -> dict[str, float]:
        return {a.axis: a.r2 for a in self.axes}

    @property
    def rmse(self) -> dict[str, float]:
        return {a.axis: a.rmse for a in self.axes}

    @property
    def mean_r2(self) -> float:
        return float(np.mean([a.r2 for a in self.axes]))

    def to_json(self) -> dict[str, object]:
        return {"rows": self.rows, "r2": self.r2, "rmse": self.rmse,
                "rmse_units": {a.axis: a.unit for a in self.axes},
                "r2_mean": self.mean_r2}


def score(true: npt.ArrayLike, pred: npt.ArrayLike) -> Scores:
    """R² = 1 − SS_res/SS_tot and RMSE for each column of (N, 4) wrenches."""
    y = np.asarray(true, dtype=np.float64)
    p = np.asarray(pred, dtype=np.float64)
    if y.shape != p.shape or y.ndim != 2 or y.shape[1] != len(OUTPUT_AXES):
        raise ValueError(f"true {y.shape} and pred {p.shape} must both be (N, 4)")
    res = ((y - p) ** 2).sum(axis=0)
    tot = ((y - y.mean(axis=0)) ** 2).sum(axis=0)
    r2 = 1.0 - res / np.where(tot > 0, tot, np.nan)
    rmse = np.sqrt(res / max(len(y), 1))
    return Scores(tuple(AxisScore(a, u, float(r), float(e))
                        for a, u, r, e in zip(OUTPUT_AXES, OUTPUT_UNITS, r2, rmse, strict=True)),
                  len(y))


def format_scores(rows: dict[str, Scores]) -> str:
    """A fixed-width table: one line per model, R² and RMSE per axis (τz RMSE in N·mm)."""
    head = f"{'model':<14}" + "".join(f"{'R² ' + a:>9}" for a in OUTPUT_AXES) + \
        f"{'R² mean':>9}" + "".join(f"{'RMSE ' + a:>10}" for a in OUTPUT_AXES)
    lines = [head, "-" * len(head)]
    for name, s in rows.items():
        rmse = [s.rmse[a] * (1000.0 if a == "tz" else 1.0) for a in OUTPUT_AXES]
        lines.append(f"{name:<14}" + "".join(f"{s.r2[a]:>9.4f}" for a in OUTPUT_AXES)
                     + f"{s.mean_r2:>9.4f}" + "".join(f"{v:>10.4f}" for v in rmse))
    lines.append("RMSE units: fx, fy, fz in N; tz in N·mm")
    return "\n".join(lines)
