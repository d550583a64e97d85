"""Fitting the card's out-of-distribution detector and setting its threshold for a rate.

The statistics come from the rows the model was fitted and validated on; the scales
and the threshold from scores on loads the detector did not see: cross-fitted by trial
(each fold's rows scored by a detector fitted on the other folds), each score divided
by its own (1 − rate/3) quantile there (the range scores never below 1.1, a tenth of
the range's half-width beyond it), and the threshold 1 on the largest: at most ``rate``
of in-distribution samples from new loads are flagged.
The plain Mahalanobis gate (for cards read by older gateways) is set at its
(1 − rate/10) quantile on the same rows.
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
DEGREE = 2
FOLDS = 5
RANGE_FLOOR = 1.1
RIDGE = 0.0  # of the reconstruction, relative to its regressors' mean energy


def _inv(cov: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    cov = cov + np.eye(len(cov)) * max(1e-12, 1e-6 * float(np.trace(cov)) / len(cov))
    return np.asarray(np.linalg.inv(cov))


def _ranges(x: npt.NDArray[np.float64]) -> tuple[list[float], list[float]]:
    lo, hi = x.min(axis=0), x.max(axis=0)
    half = np.maximum((hi - lo) / 2, 1e-9)
    return ((lo + hi) / 2).tolist(), half.tolist()


def _detector(v: npt.NDArray[np.float64], y: npt.NDArray[np.float64], degree: int,
              ridge: float) -> dict[str, Any]:
    """The detector's statistics from rows (v, y), scales 1 and threshold 1."""
    lin = fit_linear(v, y)
    w_hat = lin.predict(v)
    load_centre, load_half = _ranges(w_hat)
    wn = (w_hat - np.asarray(load_centre)) / np.asarray(load_half)
    phi = np.hstack([poly_terms(wn, degree), np.ones((len(v), 1))])
    if ridge > 0:
        gram = phi.T @ phi
        reg = np.eye(len(gram)) * ridge * float(np.trace(gram)) / len(gram)
        reg[-1, -1] = 0.0  # the constant is not shrunk
        coef = np.linalg.solve(gram + reg, phi.T @ v)
    else:  # least squares (minimum norm when a few loads leave terms undetermined)
        coef = np.linalg.lstsq(phi, v, rcond=None)[0]
    resid = v - phi @ coef
    taxel_centre, taxel_half = _ranges(v)
    return {"detector": DETECTOR, "threshold": 1.0, "degree": degree,
            "calib": lin.matrix.tolist(), "calib_offset": lin.offset.tolist(),
            "load_centre": load_centre, "load_half": load_half,
            "recon": coef[:-1].tolist(), "recon_offset": coef[-1].tolist(),
            "resid_cov_inv": _inv(np.cov(resid, rowvar=False)).tolist(),
            "taxel_centre": taxel_centre, "taxel_half": taxel_half,
            "scales": dict.fromkeys(COMPONENTS, 1.0)}


def held_out_scores(v: npt.NDArray[np.float64], y: npt.NDArray[np.float64],
                    trial: npt.NDArray[np.int64], folds: int, degree: int, ridge: float,
                    seed: int = 7) -> npt.NDArray[np.float64]:
    """(N, components) raw scores of every row from a detector fitted without its trial's
    fold (cross-fitting by trial): what the detector gives on loads it never saw."""
    ids = np.random.default_rng(seed).permutation(np.unique(trial))
    out = np.zeros((len(v), len(COMPONENTS)))
    mean, cov_inv = v.mean(axis=0), _inv(np.cov(v, rowvar=False))
    for k in range(folds):
        held = np.isin(trial, ids[k::folds])
        spec = _detector(v[~held], y[~held], degree, ridge)
        out[held] = NoveltyCheck(spec, mean, cov_inv).components(v[held])
    return out


def fit_ood(v_fit: npt.ArrayLike, y_fit: npt.ArrayLike, trial: npt.ArrayLike,
            rate: float = DEFAULT_RATE, conditions: dict[str, list[float]] | None = None,
            degree: int = DEGREE, ridge: float = RIDGE, folds: int = FOLDS,
            ) -> dict[str, Any]:
    """``input_stats`` for a card from the rows a model was fitted and validated on
    (``trial``: their load ids): per-taxel statistics, the Mahalanobis gate and the
    combined detector (``ood``), both with thresholds for ``rate`` of false alarms on
    loads not seen (cross-fitted by trial in ``folds`` folds)."""
    if not 0 < rate < 0.5:
        raise DataError(f"OOD rate {rate:g}: must be in (0, 0.5)")
    v = np.asarray(v_fit, dtype=np.float64)
    y = np.asarray(y_fit, dtype=np.float64)
    trial = np.asarray(trial, dtype=np.int64)
    loads = len(np.unique(trial))
    if loads < 2 or len(v) < v.shape[1] + 2:
        raise DataError(f"too few loads ({loads}) to set the OOD threshold: record more")
    folds = max(2, min(folds, loads))  # a few loads: fewer folds, a rougher threshold
    mean = v.mean(axis=0)
    cov_inv = _inv(np.cov(v, rowvar=False))
    spec = {"rate": rate, **_detector(v, y, degree, ridge), "cross_fitted_folds": folds}
    raw = held_out_scores(v, y, trial, folds, degree, ridge)
    # each score scaled by its own tail on unseen loads (a 1 − rate/3 quantile), so that
    # every one trips at a comparable false-alarm rate
    q = 1.0 - rate / len(COMPONENTS)
    scales = np.maximum(np.quantile(raw, q, axis=0), 1e-12)
    # a range trips no closer than RANGE_FLOOR × its half-width: new loads at the corners
    # of the calibrated box fall a little outside the training rows' hull
    ranged = [COMPONENTS.index("load_range"), COMPONENTS.index("taxel_range")]
    scales[ranged] = np.maximum(scales[ranged], RANGE_FLOOR)
    spec["scales"] = {c: float(x) for c, x in zip(COMPONENTS, scales, strict=True)}
    # threshold 1: each score has rate/3 of the budget, so together at most ``rate``
    spec["threshold"] = 1.0
    spec["cross_fitted_rate"] = float(((raw / scales).max(axis=1) > 1.0).mean())
    if conditions:
        spec["conditions"] = conditions
    d = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", v - mean, cov_inv, v - mean), 0))
    return {"mean": mean.tolist(), "std": v.std(axis=0).tolist(),
            "min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist(),
            "ood_cov_inv": cov_inv.tolist(),
            "ood_threshold": float(np.quantile(d, 1.0 - rate / 10)),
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


def refit_card_stats(card_split: dict[str, Any], ds: Any, rate: float = DEFAULT_RATE,
                     conditions: dict[str, list[float]] | None = None,
                     ) -> tuple[dict[str, Any], float]:
    """A card's ``input_stats`` fitted again from the dataset it was trained on (the
    card's split re-made from its seed: the detector sees the train + validation rows,
    as :func:`~seaskin_host.training.pipeline.train_all` does); returns them and the
    rate flagged on the test trials. The network's weights do not enter the detector,
    so a card refitted this way is what a retraining would have written."""
    from .split import held_out_of, split_by_trial

    try:
        held_out_of(ds, card_split)  # the same dataset (rows) and a recorded split
    except DataError as exc:
        raise DataError(f"refitting the OOD detector: {str(exc).split(': --held-out')[0]}; "
                        "give the dataset the model was trained on") from None
    sp = split_by_trial(ds, float(card_split["test_fraction"]),
                        float(card_split["val_fraction"]), int(card_split["seed"]))
    fitted = [d for d in (sp.train, sp.val) if len(d)]
    stats = fit_ood(np.concatenate([d.taxel_v for d in fitted]),
                    np.concatenate([d.wrench for d in fitted]),
                    np.concatenate([d.trial for d in fitted]), rate, conditions)
    check = NoveltyCheck(stats["ood"], stats["mean"], stats["ood_cov_inv"])
    on_test = float((check.distance(sp.test.taxel_v) > check.threshold).mean())
    return stats, on_test
