"""Fitting the card's out-of-distribution detector and setting its threshold for a rate.

The statistics come from the training rows; the scales and the threshold from held-out
in-distribution rows (the validation trials, never trained on): each score is divided
by its own (1 − rate/3) quantile there, and the threshold is the (1 − rate) quantile of
the largest, so that about ``rate`` of in-distribution samples are flagged.
The score itself is the gateway's own code (:mod:`seaskin_gateway.core.novelty`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.novelty import COMPONENTS, DETECTOR, NoveltyCheck, poly_terms

from .linear import fit_linear

DEFAULT_RATE = 0.01
DEGREE = 3
RIDGE = 0.0  # of the reconstruction, relative to its regressors' mean energy


def _inv(cov: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    cov = cov + np.eye(len(cov)) * max(1e-12, 1e-6 * float(np.trace(cov)) / len(cov))
    return np.asarray(np.linalg.inv(cov))


def _ranges(x: npt.NDArray[np.float64]) -> tuple[list[float], list[float]]:
    lo, hi = x.min(axis=0), x.max(axis=0)
    half = np.maximum((hi - lo) / 2, 1e-9)
    return ((lo + hi) / 2).tolist(), half.tolist()


def fit_ood(v_train: npt.ArrayLike, y_train: npt.ArrayLike, v_held: npt.ArrayLike,
            rate: float = DEFAULT_RATE, conditions: dict[str, list[float]] | None = None,
            degree: int = DEGREE, ridge: float = RIDGE,
            ) -> dict[str, Any]:
    """``input_stats`` for a card: per-taxel statistics, the Mahalanobis gate and the
    combined detector (``ood``), both with thresholds for ``rate`` on ``v_held``."""
    if not 0 < rate < 0.5:
        raise DataError(f"OOD rate {rate:g}: must be in (0, 0.5)")
    v = np.asarray(v_train, dtype=np.float64)
    held = np.asarray(v_held, dtype=np.float64)
    if len(held) < 2 or len(v) < v.shape[1] + 2:
        raise DataError("too few rows to set the OOD threshold: record more loads")
    mean = v.mean(axis=0)
    cov_inv = _inv(np.cov(v, rowvar=False))
    lin = fit_linear(v, y_train)
    w_hat = lin.predict(v)
    load_centre, load_half = _ranges(w_hat)
    wn = (w_hat - np.asarray(load_centre)) / np.asarray(load_half)
    phi = np.hstack([poly_terms(wn, degree), np.ones((len(v), 1))])
    gram = phi.T @ phi
    reg = np.eye(len(gram)) * ridge * float(np.trace(gram)) / len(gram)
    reg[-1, -1] = 0.0  # the constant is not shrunk
    coef = np.linalg.solve(gram + reg, phi.T @ v)
    resid = v - phi @ coef
    taxel_centre, taxel_half = _ranges(v)
    spec: dict[str, Any] = {
        "detector": DETECTOR, "rate": rate, "threshold": 1.0, "degree": degree,
        "calib": lin.matrix.tolist(), "calib_offset": lin.offset.tolist(),
        "load_centre": load_centre, "load_half": load_half,
        "recon": coef[:-1].tolist(), "recon_offset": coef[-1].tolist(),
        "resid_cov_inv": _inv(np.cov(resid, rowvar=False)).tolist(),
        "taxel_centre": taxel_centre, "taxel_half": taxel_half,
        "scales": dict.fromkeys(COMPONENTS, 1.0),
    }
    # each score scaled by its own tail on the held-out rows (a 1 − rate/3 quantile),
    # so that every one of them trips at a comparable false-alarm rate
    raw = NoveltyCheck(spec, mean, cov_inv).components(held)
    q = 1.0 - rate / len(COMPONENTS)
    spec["scales"] = {c: float(max(np.quantile(raw[:, k], q), 1e-12))
                      for k, c in enumerate(COMPONENTS)}
    check = NoveltyCheck(spec, mean, cov_inv)
    spec["threshold"] = float(np.quantile(check.distance(held), 1.0 - rate))
    if conditions:
        spec["conditions"] = conditions
    d_held = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", held - mean, cov_inv, held - mean), 0))
    return {"mean": mean.tolist(), "std": v.std(axis=0).tolist(),
            "min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist(),
            "ood_cov_inv": cov_inv.tolist(),
            "ood_threshold": float(np.quantile(d_held, 1.0 - rate)),
            "ood_distance": "sqrt((v - mean)^T ood_cov_inv (v - mean)), v in volts",
            "ood_rate": rate, "ood": spec}


#: How far outside the recorded conditions still counts as inside: pressure ±10 kPa
#: (a metre of water, the weather's few kPa), temperature ±2 °C.
CONDITION_MARGIN = {"pressure_kpa": 10.0, "temperature_c": 2.0}


def conditions_of(summaries: list[dict[str, Any]]) -> dict[str, list[float]]:
    """Pressure (kPa) and temperature (°C) ranges over datasets' recorded conditions,
    widened by :data:`CONDITION_MARGIN`."""
    out: dict[str, list[float]] = {}
    for key, margin in CONDITION_MARGIN.items():
        vals = [float(c[key]) for s in summaries
                if isinstance(c := s.get("conditions", {}), dict) and key in c]
        if vals:
            out[key] = [round(min(vals) - margin, 3), round(max(vals) + margin, 3)]
    return out
