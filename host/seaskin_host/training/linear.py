"""The linear calibration matrix: how commercial F/T sensors are calibrated.

wrench ≈ C · v + b, with C (4 × n_taxels) and b fitted by least squares.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class LinearCalibration:
    matrix: npt.NDArray[np.float64]  # (4, n_taxels)
    offset: npt.NDArray[np.float64]  # (4,)

    def predict(self, taxel_v: npt.ArrayLike) -> npt.NDArray[np.float64]:
        return np.asarray(taxel_v, dtype=np.float64) @ self.matrix.T + self.offset


def fit_linear(taxel_v: npt.ArrayLike, wrench: npt.ArrayLike) -> LinearCalibration:
    v = np.asarray(taxel_v, dtype=np.float64)
    y = np.asarray(wrench, dtype=np.float64)
    a = np.hstack([v, np.ones((len(v), 1))])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    return LinearCalibration(np.asarray(coef[:-1].T, dtype=np.float64),
                             np.asarray(coef[-1], dtype=np.float64))
