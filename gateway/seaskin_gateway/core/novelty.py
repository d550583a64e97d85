"""The out-of-distribution score of a model card's ``input_stats["ood"]`` (pure, cheap).

Three scores of the baseline-subtracted taxel volts Ṽ, each divided by its own scale
(its tail on held-out in-distribution trials), and the largest of them is the score the
gateway compares with ``threshold`` (set on those trials for the card's ``rate`` of
false alarms):

* ``residual``: Mahalanobis distance of the reconstruction residual Ṽ − R·φ(ŵ) − r₀,
  where ŵ = C·Ṽ + c is the card's linear calibration and φ(ŵ) its monomials up to
  ``degree``. Seven taxels carry four loads: a skin's responses lie on a 4-dimensional
  surface, and another skin, a dead or drifting taxel or a contact elsewhere leaves it;
* ``load_range``: max over fx, fy, fz, τz of |ŵ − centre| / half-range of the training
  loads (loads beyond the calibrated ranges);
* ``taxel_range``: the same per taxel, on Ṽ against the training volts' range;
* ``contact`` (cards fitted with a contact-spread run, ``ood.contact``): where the
  contact centre is. A contact c (mm, x and y) off the calibrated centre adds about
  (c_x·Gₓ + c_y·G_y)·u to Ṽ, u = ŵ / half-range (proportional to the load): ĉ is its
  maximum a posteriori estimate per sample (the residual's covariance, a prior of
  ``prior_mm`` 1 σ: at light loads ĉ shrinks to 0, where the offset changes nothing),
  removed from the residual above, and its radius over ``limit_mm`` is the score. So a
  regrasp a millimetre or two off is no novelty, and a contact beyond the limit is one,
  whatever the load. With ``degree`` 2 (``ood.contact.degree``; 1 when absent) the
  offset's effect is c·G·ψ(u), ψ the monomials of u up to that degree: an offset moves
  the torsion's lever arm and the proximity weighting of every load, so its pattern
  changes with the load's mix, not only its size.

The card's plain Mahalanobis gate (``ood_cov_inv``, ``ood_threshold``) is not part of
it: loads at the corners of the calibrated ranges are far in that metric yet ordinary,
and the range scores catch loads beyond them. ``conditions`` (pressure kPa and
temperature °C ranges of the training data) is checked by
:meth:`NoveltyCheck.conditions_ok`, from the DEPTH frames, not from Ṽ.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from .flags import OodCheck

FloatArray = npt.NDArray[np.float64]
COMPONENTS = ("residual", "load_range", "taxel_range")
CONTACT = "contact"
DETECTOR = "max of scaled residual, load_range, taxel_range (v2)"
DETECTOR_CONTACT = "max of scaled residual, load_range, taxel_range, contact (v3)"
DETECTOR_CONTACT2 = ("max of scaled residual, load_range, taxel_range, contact with "
                     "degree-2 load terms (v4)")


def poly_terms(w: FloatArray, degree: int) -> FloatArray:
    """Every monomial of the columns of ``w`` of order 1..``degree`` (no constant), per
    row: the reconstruction's regressors (4 loads: 14 terms at degree 2, 34 at 3)."""
    cols = [w]
    prev: list[tuple[int, ...]] = [(i,) for i in range(w.shape[1])]
    for _ in range(degree - 1):
        prev = [(*p, j) for p in prev for j in range(p[-1], w.shape[1])]
        cols.append(np.column_stack([np.prod(w[:, list(p)], axis=1) for p in prev]))
    return np.hstack(cols)


def _pairs(k: int) -> tuple[list[int], list[int]]:
    """The column pairs (i ≤ j) of the degree-2 monomials, in :func:`poly_terms` order."""
    pairs = [(i, j) for i in range(k) for j in range(i, k)]
    return [i for i, _ in pairs], [j for _, j in pairs]


class NoveltyCheck(OodCheck):
    """The card's v2 detector; ``distance`` is the combined, scaled score."""

    def __init__(self, spec: Mapping[str, Any], mean: Any, cov_inv: Any) -> None:
        super().__init__(mean, cov_inv, float(spec["threshold"]))
        f = np.float64
        self.calib = np.asarray(spec["calib"], f)  # (4, n)
        self.calib_offset = np.asarray(spec["calib_offset"], f)  # (4,)
        self.load_centre = np.asarray(spec["load_centre"], f)
        self.load_half = np.asarray(spec["load_half"], f)
        self.degree = int(spec.get("degree", 2))
        self.recon = np.asarray(spec["recon"], f)  # (terms, n), on (ŵ − centre) / half
        self.recon_offset = np.asarray(spec["recon_offset"], f)
        self.resid_cov_inv = np.asarray(spec["resid_cov_inv"], f)
        self.taxel_centre = np.asarray(spec["taxel_centre"], f)
        self.taxel_half = np.asarray(spec["taxel_half"], f)
        cm = spec.get(CONTACT)
        self.components_names = COMPONENTS + ((CONTACT,) if cm else ())
        self.scales = np.asarray([spec["scales"][c] for c in self.components_names], f)
        self.contact_gain = np.asarray(cm["gain"], f) if cm else None  # (2, terms, n)
        self.contact_degree = int(cm.get("degree", 1)) if cm else 1
        self.contact_precision = 1.0 / float(cm["prior_mm"]) ** 2 if cm else 0.0
        self.rate = float(spec.get("rate", float("nan")))
        cond = spec.get("conditions") or {}
        self.pressure_kpa = tuple(cond["pressure_kpa"]) if "pressure_kpa" in cond else None
        self.temperature_c = (tuple(cond["temperature_c"]) if "temperature_c" in cond
                              else None)
        n = self.mean.shape[0]
        terms = poly_terms(np.zeros((1, 4)), self.degree).shape[1]
        shapes = {"calib": (self.calib.shape, (4, n)), "recon": (self.recon.shape, (terms, n)),
                  "resid_cov_inv": (self.resid_cov_inv.shape, (n, n)),
                  "taxel_half": (self.taxel_half.shape, (n,)),
                  "load_half": (self.load_half.shape, (4,))}
        if self.contact_gain is not None:
            c_terms = poly_terms(np.zeros((1, 4)), self.contact_degree).shape[1]
            shapes["contact.gain"] = (self.contact_gain.shape, (2, c_terms, n))
        for key, (got, want) in shapes.items():
            if got != want:
                raise ValueError(f"ood.{key} has shape {list(got)}, expected {list(want)}")
        # the per-call work, folded once: calibration in normalised loads, the monomials'
        # column pairs, the residual whitened (Σ⁻¹ = L·Lᵀ: Mahalanobis is |r·L|)
        self._w_mat = self.calib.T / self.load_half
        self._w_off = (self.calib_offset - self.load_centre) / self.load_half
        self._u_off = self.calib_offset / self.load_half  # u = ŵ / half = w + centre / half
        self._pairs = (_pairs(4) if self.degree == 2 else None)
        self._c_pairs = _pairs(4)
        try:
            self._white = np.linalg.cholesky(self.resid_cov_inv)
        except np.linalg.LinAlgError:
            raise ValueError("ood.resid_cov_inv is not positive definite") from None
        self._recon_w = self.recon @ self._white
        self._recon_off_w = self.recon_offset @ self._white
        if self.contact_gain is not None:
            self._gain_w = self.contact_gain @ self._white  # (2, 4, n) whitened

    def components(self, taxel_v: FloatArray) -> FloatArray:
        """(N, k) scores in :attr:`components_names` order, each divided by its scale."""
        v = np.asarray(taxel_v, dtype=np.float64)
        w = v @ self._w_mat + self._w_off  # (ŵ − centre) / half
        phi = self._phi(w)
        # the residual, whitened: (v − R·φ − r₀)·L
        z = v @ self._white - phi @ self._recon_w - self._recon_off_w
        cols: list[FloatArray] = []
        if self.contact_gain is not None:
            c, z = self._contact(w + (self._u_off - self._w_off), z)
            cols = [np.sqrt(np.einsum("ij,ij->i", c, c))]
        return np.column_stack([
            np.sqrt(np.einsum("ij,ij->i", z, z)),
            np.abs(w).max(axis=1),
            (np.abs(v - self.taxel_centre) / self.taxel_half).max(axis=1),
            *cols,
        ]) / self.scales

    def _phi(self, w: FloatArray) -> FloatArray:
        if self._pairs is None:
            return poly_terms(w, self.degree)
        a, b = self._pairs
        return np.hstack([w, w[:, a] * w[:, b]])

    def _contact(self, u: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """ĉ (N, 2) mm, and the whitened residual ``z`` without its contact part (the
        weighted least squares with the prior: a 2×2 solve a row)."""
        if self.contact_degree == 2:
            a_, b_ = self._c_pairs
            u = np.hstack([u, u[:, a_] * u[:, b_]])
        elif self.contact_degree > 2:
            u = poly_terms(u, self.contact_degree)
        bx, by = u @ self._gain_w[0], u @ self._gain_w[1]  # (N, n) per mm, whitened
        p = self.contact_precision
        a = np.einsum("ij,ij->i", bx, bx) + p
        b = np.einsum("ij,ij->i", bx, by)
        d = np.einsum("ij,ij->i", by, by) + p
        gx, gy = np.einsum("ij,ij->i", bx, z), np.einsum("ij,ij->i", by, z)
        det = a * d - b * b  # ≥ p² > 0
        cx, cy = (d * gx - b * gy) / det, (a * gy - b * gx) / det
        return np.column_stack([cx, cy]), z - cx[:, None] * bx - cy[:, None] * by

    def contact_mm(self, taxel_v: FloatArray) -> FloatArray:
        """ĉ (N, 2): the contact centre's estimated offset, mm (cards with ``contact``)."""
        if self.contact_gain is None:
            raise ValueError("this card's detector has no contact model")
        v = np.asarray(taxel_v, dtype=np.float64)
        w = v @ self._w_mat + self._w_off
        z = v @ self._white - self._phi(w) @ self._recon_w - self._recon_off_w
        return self._contact(w + (self._u_off - self._w_off), z)[0]

    def distance(self, taxel_v: FloatArray) -> FloatArray:
        return np.asarray(self.components(taxel_v).max(axis=1))

    def conditions_ok(self, pressure_pa: FloatArray, temperature_c: FloatArray | None = None,
                      ) -> npt.NDArray[np.bool_]:
        """True where pressure (and temperature, if given) are inside the training range."""
        p = np.asarray(pressure_pa, dtype=np.float64) / 1e3
        ok = np.ones(p.shape, bool)
        if self.pressure_kpa is not None:
            ok &= (p >= self.pressure_kpa[0]) & (p <= self.pressure_kpa[1])
        if temperature_c is not None and self.temperature_c is not None:
            t = np.asarray(temperature_c, dtype=np.float64)
            ok &= (t >= self.temperature_c[0]) & (t <= self.temperature_c[1])
        return ok
