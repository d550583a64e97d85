"""Fitting the card's out-of-distribution detector and setting its threshold for a rate.

The statistics come from the rows the model was fitted and validated on; the scales
and the threshold from scores on loads the detector did not see: cross-fitted by trial
(each fold's rows scored by a detector fitted on the other folds), each score divided
by its own bound there, and the threshold 1 on the largest. A load's samples are one
draw (40 hold samples of one load differ by noise alone; a load is flagged whole or
not at all), so the bound is over loads: each score's scale is the k-th largest of the
n cross-fitted loads' largest scores, k = ⌊(n + 1)·rate/m⌋ (m scores), which a new
load of the same distribution exceeds anywhere with probability ≤ k/(n + 1) ≤ rate/m
(the conformal quantile; the range scores never below 1.1, a tenth of the range's
half-width beyond it): at most ``rate`` of new in-distribution loads, and so of their
samples, are flagged.
The plain Mahalanobis gate (for cards read by older gateways) is set at its
(1 − rate/10) quantile on the same rows.
The score itself is the gateway's own code (:mod:`seaskin_gateway.core.novelty`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.novelty import (
    COMPONENTS,
    CONTACT,
    DETECTOR,
    DETECTOR_CONTACT,
    DETECTOR_CONTACT2,
    NoveltyCheck,
    poly_terms,
)

from .linear import fit_linear

DEFAULT_RATE = 0.01
DEGREE = 2
FOLDS = 5
RANGE_FLOOR = 1.1
RIDGE = 0.0  # of the reconstruction, relative to its regressors' mean energy
#: The contact model's prior (1 σ, mm) and the offset beyond which a contact is novel:
#: the simulated gripper regrasps within 1 mm (1 σ); issue 14 calls 3 mm off a novelty.
CONTACT_PRIOR_MM = 1.0
CONTACT_LIMIT_MM = 2.0
#: The contact model's load terms: 1, c·u; 2, c·(u and its products), see
#: :mod:`seaskin_gateway.core.novelty`. On skin DV-0100 (300 loads + a 300-load spread
#: run) degree 2 detects a 3 mm offset 89.8 % (degree 1: 84.1 %) and flags 1.0 % of the
#: spread's unseen regrasps (1.7 %); degree 3 overfits (88.9 %, 3.3 %).
CONTACT_DEGREE = 2


def _inv(cov: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    cov = cov + np.eye(len(cov)) * max(1e-12, 1e-6 * float(np.trace(cov)) / len(cov))
    return np.asarray(np.linalg.inv(cov))


def _ranges(x: npt.NDArray[np.float64]) -> tuple[list[float], list[float]]:
    lo, hi = x.min(axis=0), x.max(axis=0)
    half = np.maximum((hi - lo) / 2, 1e-9)
    return ((lo + hi) / 2).tolist(), half.tolist()


def _detector(v: npt.NDArray[np.float64], y: npt.NDArray[np.float64], degree: int,
              ridge: float, contact: npt.NDArray[np.float64] | None = None,
              prior_mm: float = CONTACT_PRIOR_MM, limit_mm: float = CONTACT_LIMIT_MM,
              ranged: npt.NDArray[np.bool_] | None = None,
              contact_degree: int = CONTACT_DEGREE) -> dict[str, Any]:
    """The detector's statistics from rows (v, y), scales 1 and threshold 1; with
    ``contact`` (N, 2 mm: each row's contact centre off the calibrated one) the
    reconstruction also has the contact's terms c·u, u = ŵ / half-range, and the card a
    contact model (:class:`~seaskin_gateway.core.novelty.NoveltyCheck`). The load and
    taxel ranges come from the ``ranged`` rows (all when None): a spread run's ŵ are
    skewed by its contacts and would widen them. So do the bounds of the model's own
    estimate (``estimate_range``): the loads ``y`` of those rows, :data:`RANGE_FLOOR`
    half-ranges about their centre."""
    keep = slice(None) if ranged is None or not ranged.any() else ranged
    lin = fit_linear(v, y)
    w_hat = lin.predict(v)
    load_centre, load_half = _ranges(w_hat[keep])
    wn = (w_hat - np.asarray(load_centre)) / np.asarray(load_half)
    phi = np.hstack([poly_terms(wn, degree), np.ones((len(v), 1))])
    n_phi = phi.shape[1]
    if contact is not None:
        u = poly_terms(w_hat / np.asarray(load_half), contact_degree)
        phi = np.hstack([phi, contact[:, :1] * u, contact[:, 1:2] * u])
    if ridge > 0:
        gram = phi.T @ phi
        reg = np.eye(len(gram)) * ridge * float(np.trace(gram)) / len(gram)
        reg[n_phi - 1, n_phi - 1] = 0.0  # the constant is not shrunk
        coef = np.linalg.solve(gram + reg, phi.T @ v)
    else:  # least squares (minimum norm when a few loads leave terms undetermined)
        coef = np.linalg.lstsq(phi, v, rcond=None)[0]
    resid = v - phi @ coef
    taxel_centre, taxel_half = _ranges(v[keep])
    est_centre, est_half = _ranges(y[keep])
    spec: dict[str, Any] = {
        "detector": (DETECTOR if contact is None else DETECTOR_CONTACT if contact_degree == 1
                     else DETECTOR_CONTACT2), "threshold": 1.0,
        "degree": degree, "calib": lin.matrix.tolist(), "calib_offset": lin.offset.tolist(),
        "load_centre": load_centre, "load_half": load_half,
        "recon": coef[:n_phi - 1].tolist(), "recon_offset": coef[n_phi - 1].tolist(),
        "resid_cov_inv": _inv(np.cov(resid, rowvar=False)).tolist(),
        "taxel_centre": taxel_centre, "taxel_half": taxel_half,
        "scales": dict.fromkeys(COMPONENTS, 1.0),
        "estimate_range": {"centre": est_centre, "half": est_half, "limit": RANGE_FLOOR}}
    if contact is not None:
        gain = coef[n_phi:].reshape(2, -1, v.shape[1])
        spec[CONTACT] = {"gain": gain.tolist(), "prior_mm": prior_mm, "limit_mm": limit_mm,
                         **({"degree": contact_degree} if contact_degree != 1 else {})}
        spec["scales"][CONTACT] = 1.0
    return spec


def load_bound(raw: npt.NDArray[np.float64], trial: npt.NDArray[np.int64], share: float,
               ) -> tuple[npt.NDArray[np.float64], int]:
    """Per column of ``raw`` (N, k; rows grouped into loads by ``trial``) the k-th largest
    of the n loads' largest values, k = ⌊(n + 1)·share⌋ (at least 1: with fewer than
    1 / share − 1 loads, the largest, a weaker bound than ``share``), and n. A new load
    exchangeable with these exceeds it in any of its samples with probability at most
    k / (n + 1) ≤ ``share``. A row quantile (the scale before) counts a load's samples as
    independent draws: they are one, and a held-out set of ~200 loads flagged whole loads
    beyond it, each 0.5 % of its samples."""
    ids, inv = np.unique(trial, return_inverse=True)
    peak = np.full((len(ids), raw.shape[1]), -np.inf)
    np.maximum.at(peak, inv, raw)
    k = max(1, int(np.floor((len(ids) + 1) * share)))
    return np.sort(peak, axis=0)[len(ids) - min(k, len(ids))], len(ids)


def held_out_scores(v: npt.NDArray[np.float64], y: npt.NDArray[np.float64],
                    trial: npt.NDArray[np.int64], folds: int, degree: int, ridge: float,
                    seed: int = 7, contact: npt.NDArray[np.float64] | None = None,
                    ranged: npt.NDArray[np.bool_] | None = None,
                    contact_degree: int = CONTACT_DEGREE) -> npt.NDArray[np.float64]:
    """(N, components) raw scores of every row from a detector fitted without its trial's
    fold (cross-fitting by trial): what the detector gives on loads it never saw."""
    ids = np.random.default_rng(seed).permutation(np.unique(trial))
    out = np.zeros((len(v), len(COMPONENTS) + (contact is not None)))
    mean, cov_inv = v.mean(axis=0), _inv(np.cov(v, rowvar=False))
    for k in range(folds):
        held = np.isin(trial, ids[k::folds])
        spec = _detector(v[~held], y[~held], degree, ridge,
                         None if contact is None else contact[~held],
                         ranged=None if ranged is None else ranged[~held],
                         contact_degree=contact_degree)
        out[held] = NoveltyCheck(spec, mean, cov_inv).components(v[held])
    return out


def fit_ood(v_fit: npt.ArrayLike, y_fit: npt.ArrayLike, trial: npt.ArrayLike,
            rate: float = DEFAULT_RATE, conditions: dict[str, list[float]] | None = None,
            degree: int = DEGREE, ridge: float = RIDGE, folds: int = FOLDS,
            contact: npt.ArrayLike | None = None, contact_limit_mm: float = CONTACT_LIMIT_MM,
            ranged: npt.ArrayLike | None = None,
            contact_degree: int = CONTACT_DEGREE) -> dict[str, Any]:
    """``input_stats`` for a card from the rows a model was fitted and validated on
    (``trial``: their load ids): per-taxel statistics, the Mahalanobis gate and the
    combined detector (``ood``), both with thresholds for ``rate`` of false alarms on
    loads not seen (cross-fitted by trial in ``folds`` folds). ``contact`` (N, 2 mm):
    each row's contact centre, from runs that include the gripper's contact spread
    (the detector then has a contact model, its score the radius over
    ``contact_limit_mm``); ``ranged``: the rows whose loads and volts set the ranges
    (the calibration's, not the spread's); ``contact_degree``: the contact model's load
    terms (:data:`CONTACT_DEGREE`)."""
    if not 0 < rate < 0.5:
        raise DataError(f"OOD rate {rate:g}: must be in (0, 0.5)")
    v = np.asarray(v_fit, dtype=np.float64)
    y = np.asarray(y_fit, dtype=np.float64)
    trial = np.asarray(trial, dtype=np.int64)
    c = None if contact is None else np.asarray(contact, dtype=np.float64)
    if c is not None and c.shape != (len(v), 2):
        raise DataError(f"contact centres: {c.shape}, expected ({len(v)}, 2)")
    loads = len(np.unique(trial))
    if loads < 2 or len(v) < v.shape[1] + 2:
        raise DataError(f"too few loads ({loads}) to set the OOD threshold: record more")
    folds = max(2, min(folds, loads))  # a few loads: fewer folds, a rougher threshold
    mean = v.mean(axis=0)
    cov_inv = _inv(np.cov(v, rowvar=False))
    rg = None if ranged is None else np.asarray(ranged, dtype=bool)
    spec = {"rate": rate, **_detector(v, y, degree, ridge, c, limit_mm=contact_limit_mm,
                                      ranged=rg, contact_degree=contact_degree),
            "cross_fitted_folds": folds}
    raw = held_out_scores(v, y, trial, folds, degree, ridge, contact=c, ranged=rg,
                          contact_degree=contact_degree)
    names = [*COMPONENTS, *([CONTACT] if c is not None else [])]
    # each score scaled by its own tail on unseen ordinary loads (rate/m of them beyond
    # it), so that every one trips at a comparable false-alarm rate; the contact's by its
    # limit (a statement about the gripper, not a quantile). Ordinary: a spread run's
    # regrasps beyond the limit are novelties by that statement, not the tail to accept.
    ordinary = (np.ones(len(v), bool) if c is None
                else np.hypot(c[:, 0], c[:, 1]) < contact_limit_mm)
    if not ordinary.any():
        raise DataError(f"every load's contact is beyond the {contact_limit_mm:g} mm limit: "
                        "no ordinary loads to set the OOD scales on")
    scales, n_loads = load_bound(raw[ordinary], trial[ordinary], rate / len(names))
    scales = np.maximum(scales, 1e-12)
    if c is not None:
        scales[names.index(CONTACT)] = contact_limit_mm
    # a range trips no closer than RANGE_FLOOR × its half-width: new loads at the corners
    # of the calibrated box fall a little outside the training rows' hull
    ranged = [COMPONENTS.index("load_range"), COMPONENTS.index("taxel_range")]
    scales[ranged] = np.maximum(scales[ranged], RANGE_FLOOR)
    spec["scales"] = {k: float(x) for k, x in zip(names, scales, strict=True)}
    # threshold 1: each score has rate/k of the budget, so together at most ``rate``
    spec["threshold"] = 1.0
    spec["cross_fitted_rate"] = float(((raw / scales).max(axis=1) > 1.0).mean())
    spec["cross_fitted_loads"] = n_loads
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
                     spreads: list[Any] | None = None,
                     contact_limit_mm: float = CONTACT_LIMIT_MM,
                     estimate: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]
                     | None = None) -> tuple[dict[str, Any], dict[str, float]]:
    """A card's ``input_stats`` fitted again from the dataset it was trained on (the
    card's split re-made from its seed: the detector sees the train + validation rows,
    as :func:`~seaskin_host.training.pipeline.train_all` does) and the contact-spread
    datasets ``spreads``; returns them and the rates flagged on the test trials
    (``ood_rate_on_test``, and ``ood_rate_on_spread_test``; ``estimate``: the card's
    model, for its estimates' bounds). The network's weights do not enter the detector,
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
    stats, rates = detector_for(fitted, sp.test, list(spreads or []), card_split, rate,
                                conditions, contact_limit_mm, estimate)
    return stats, rates


def detector_for(fitted: list[Any], test: Any, spreads: list[Any], split: dict[str, Any],
                 rate: float, conditions: dict[str, list[float]] | None,
                 contact_limit_mm: float = CONTACT_LIMIT_MM,
                 estimate: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]
                 | None = None) -> tuple[dict[str, Any], dict[str, float]]:
    """``input_stats`` from the model's fitted parts and the contact spreads, and the
    rates flagged on the test trials of each (metrics for the card); with ``estimate``
    (the model, Ṽ → wrench) the rates count its estimates beyond the card's bounds as
    the gateway does."""
    v, y, tr, c, spread_tests, own = detector_rows(fitted, spreads, split)
    stats = fit_ood(v, y, tr, rate, conditions, contact=c, ranged=own,
                    contact_limit_mm=contact_limit_mm)
    check = NoveltyCheck(stats["ood"], stats["mean"], stats["ood_cov_inv"])

    def flagged(tv: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        return check.outside(tv, None if estimate is None else estimate(tv))

    # a spread run the model was trained on too has its test trials in ``test``: they are
    # the spread's (regrasps, some rightly beyond the limit), not in-distribution ones
    in_test = _spread_rows(test, spreads)
    hit = flagged(test.taxel_v)
    rates = {"ood_rate_on_test": float(hit[~in_test].mean()) if (~in_test).any()
             else float("nan")}
    vs = [t.taxel_v for t in spread_tests]
    if vs or in_test.any():
        spread_hits = [flagged(v) for v in vs] + [hit[in_test]]
        rates["ood_rate_on_spread_test"] = float(np.concatenate(spread_hits).mean())
    return stats, rates


def _loads_contacts(source: Any, what: str) -> npt.NDArray[np.float64]:
    """The contact centres (mm) of every load of a testbed run, from the ``loads.csv``
    beside its reference (``source``: a dataset summary's ``source``)."""
    import csv
    from pathlib import Path

    ref = (source or {}).get("reference")
    path = Path(str(ref)).parent / "loads.csv" if ref else None
    if path is None or not path.exists():
        raise DataError(f"{path or what}: no loads.csv with the contact centres "
                        "(contact_x_mm, contact_y_mm) beside the reference")
    with open(path, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    try:
        return np.array([[float(r["contact_x_mm"]), float(r["contact_y_mm"])] for r in rows])
    except (KeyError, ValueError) as exc:
        raise DataError(f"{path}: no contact centres ({exc})") from None


def contacts_of(ds: Any) -> npt.NDArray[np.float64]:
    """Each row's contact centre (mm, x and y) off the calibrated one, from the testbed's
    ``loads.csv`` beside the dataset's reference (``seaskin-sim testbed`` writes it; a
    real rig logs where it pressed), by the row's trial (its load's index); for a
    combined dataset (``train --data A --data B``), each part's own."""
    from seaskin_host.dataset.store import TRIAL_STRIDE

    parts = ds.summary.get("parts")
    sources = ([p.get("source") for p in parts] if parts else [ds.summary.get("source")])
    part = ds.trial // TRIAL_STRIDE if parts else np.zeros(len(ds.trial), np.int64)
    local = ds.trial % TRIAL_STRIDE if parts else ds.trial
    out = np.zeros((len(ds.trial), 2))
    for k in np.unique(part):
        c = _loads_contacts(sources[int(k)], "a dataset without a source")
        rows = part == k
        if len(local[rows]) and int(local[rows].max()) >= len(c):
            raise DataError(f"{len(c)} loads in the contact list of part {int(k) + 1}, the "
                            f"dataset has trial {int(local[rows].max())}")
        out[rows] = c[local[rows]]
    return out


def _spread_rows(ds: Any, spreads: list[Any]) -> npt.NDArray[np.bool_]:
    """Rows of a (combined) dataset that come from one of the contact-spread runs."""
    from seaskin_host.dataset.store import TRIAL_STRIDE

    parts = ds.summary.get("parts")
    srcs = [sp.summary.get("source") for sp in spreads]
    if not parts or not srcs:
        return np.zeros(len(ds.trial), bool)
    is_spread = np.array([p.get("source") in srcs for p in parts])
    return np.asarray(is_spread[ds.trial // TRIAL_STRIDE], dtype=bool)


def detector_rows(fitted: list[Any], spreads: list[Any], split: dict[str, Any],
                  ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                             npt.NDArray[np.int64], npt.NDArray[np.float64] | None,
                             list[Any], npt.NDArray[np.bool_]]:
    """The rows the detector is fitted on: ``fitted`` (the model's train + validation
    parts) and, from each contact-spread dataset, its train + validation trials (split
    as the model's, by ``split`` seed and fractions; trial ids kept apart), with every
    row's contact centre when there are spreads. Also returns the spreads' test parts
    and which rows are the model's own (they set the ranges)."""
    from seaskin_host.dataset.store import TRIAL_STRIDE

    from .split import split_by_trial

    v = [d.taxel_v for d in fitted]
    y = [d.wrench for d in fitted]
    tr = [d.trial for d in fitted]
    own = sum(len(d) for d in fitted)
    if not spreads:
        return (np.concatenate(v), np.concatenate(y), np.concatenate(tr), None, [],
                np.ones(own, bool))
    c = [contacts_of(d) for d in fitted]
    # a spread run the model was also trained on (``--data`` and ``--ood-spread``) is in
    # the fitted rows already (split with them); it does not set the ranges
    in_fitted = [sp for sp in spreads
                 if any(sp.summary.get("source") in [p.get("source") for p in
                                                     d.summary.get("parts") or []]
                        for d in fitted)]
    own_rows = [~_spread_rows(d, spreads) for d in fitted]
    base = max(int(d.trial.max()) // TRIAL_STRIDE for d in fitted if len(d))  # ids apart
    tests = []
    for k, ds in enumerate(spreads):
        if any(ds is x for x in in_fitted):
            continue
        cs = contacts_of(ds)
        sp = split_by_trial(ds, float(split.get("test_fraction", 0.2)),
                            float(split.get("val_fraction", 0.1)), int(split.get("seed", 7)))
        for part in (sp.train, sp.val):
            if len(part):
                keep = np.isin(ds.trial, np.unique(part.trial))
                v.append(ds.taxel_v[keep])
                y.append(ds.wrench[keep])
                tr.append(ds.trial[keep] + (base + k + 1) * TRIAL_STRIDE)
                c.append(cs[keep])
        tests.append(sp.test)
    vv = np.concatenate(v)
    ranged = np.zeros(len(vv), bool)
    ranged[:own] = np.concatenate(own_rows)
    return vv, np.concatenate(y), np.concatenate(tr), np.concatenate(c), tests, ranged
