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

Beside the score, ``estimate_range`` (``centre``, ``half`` per output axis and a
``limit``, as a ratio of the half-range) bounds the model's own estimate: a sample whose
estimate lies more than ``limit`` half-ranges from the centre of the loads the model was
calibrated on is out of distribution too (:meth:`OodCheck.outside`). The linear ŵ of
``load_range`` under-reads a skin past its calibrated loads, where its taxels saturate
and their response bends; the network's estimate, fitted to the bend, reads such loads
beyond the range (figures: docs/host-tools.md).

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


def _pairs(k: int) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """The column pairs (i ≤ j) of the degree-2 monomials, in :func:`poly_terms` order."""
    pairs = [(i, j) for i in range(k) for j in range(i, k)]
    return (np.array([i for i, _ in pairs], np.intp), np.array([j for _, j in pairs], np.intp))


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
        er = spec.get("estimate_range")
        if er:
            centre = np.asarray(er.get("centre", ()), f)
            half = np.asarray(er.get("half", ()), f)
            limit = float(er.get("limit", 0.0))
            if centre.shape != (4,) or half.shape != (4,) or not limit > 0:
                raise ValueError("ood.estimate_range needs centre and half over fx, fy, fz, "
                                 f"tz and a positive limit (got {list(centre.shape)}, "
                                 f"{list(half.shape)}, {limit})")
            self.estimate_lo, self.estimate_hi = centre - limit * half, centre + limit * half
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
        self._u_of_w = self._u_off - self._w_off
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
        """(N, k) scores in :attr:`components_names` order, each divided by its scale.

        ŵ's normalised loads w = (ŵ − centre) / half; the residual whitened,
        (v − R·φ − r₀)·L."""
        return self.scored(taxel_v)[0]

    def _phi(self, w: FloatArray) -> FloatArray:
        if self._pairs is None:
            return poly_terms(w, self.degree)
        a, b = self._pairs
        k = w.shape[1]
        out = np.empty((w.shape[0], k + a.shape[0]))
        out[:, :k] = w
        np.multiply(w[:, a], w[:, b], out=out[:, k:])
        return out

    def _contact(self, u: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """ĉ (N, 2) mm, and the whitened residual ``z`` without its contact part (the
        weighted least squares with the prior: a 2×2 solve a row)."""
        cx, cy, z, _ = self._solve(u, z)
        return np.column_stack([cx, cy]), z

    def _contact_info(self, u: FloatArray, z: FloatArray,
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """ĉ, the residual without it, and each row's information about c without the
        prior: (N, 5) columns bxᵀbx, bxᵀby, byᵀby, bxᵀz, byᵀz (:class:`GraspNovelty`
        pools them over a contact)."""
        cx, cy, z, info = self._solve(u, z)
        return np.column_stack([cx, cy]), z, np.column_stack(info)

    def _solve(self, u: FloatArray, z: FloatArray) -> tuple[
            FloatArray, FloatArray, FloatArray, tuple[FloatArray, ...]]:
        """ĉ's columns cx, cy, the residual without the contact, and the information
        columns of :meth:`_contact_info` (unstacked)."""
        if self.contact_degree == 2:
            a_, b_ = self._c_pairs
            u = np.hstack([u, u[:, a_] * u[:, b_]])
        elif self.contact_degree > 2:
            u = poly_terms(u, self.contact_degree)
        bx, by = u @ self._gain_w[0], u @ self._gain_w[1]  # (N, n) per mm, whitened
        p = self.contact_precision
        a0 = np.einsum("ij,ij->i", bx, bx)
        b = np.einsum("ij,ij->i", bx, by)
        d0 = np.einsum("ij,ij->i", by, by)
        gx, gy = np.einsum("ij,ij->i", bx, z), np.einsum("ij,ij->i", by, z)
        a, d = a0 + p, d0 + p
        det = a * d - b * b  # ≥ p² > 0
        cx, cy = (d * gx - b * gy) / det, (a * gy - b * gx) / det
        return cx, cy, z - cx[:, None] * bx - cy[:, None] * by, (a0, b, d0, gx, gy)

    def _wz(self, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The normalised loads w and the whitened reconstruction residual z."""
        w = v @ self._w_mat + self._w_off
        return w, v @ self._white - self._phi(w) @ self._recon_w - self._recon_off_w

    def scored(self, taxel_v: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        """:meth:`components`, and each row's contact information (None without a contact
        model; see :meth:`_contact_info`)."""
        v = np.asarray(taxel_v, dtype=np.float64)
        w, z = self._wz(v)
        cols: list[FloatArray] = []
        info = None
        if self.contact_gain is not None:
            c, z, info = self._contact_info(w + self._u_of_w, z)
            cols = [np.sqrt(np.einsum("ij,ij->i", c, c))]
        return np.column_stack([
            np.sqrt(np.einsum("ij,ij->i", z, z)),
            np.abs(w).max(axis=1),
            (np.abs(v - self.taxel_centre) / self.taxel_half).max(axis=1),
            *cols,
        ]) / self.scales, info

    def contact_mm(self, taxel_v: FloatArray) -> FloatArray:
        """ĉ (N, 2): the contact centre's estimated offset, mm (cards with ``contact``)."""
        if self.contact_gain is None:
            raise ValueError("this card's detector has no contact model")
        v = np.asarray(taxel_v, dtype=np.float64)
        w, z = self._wz(v)
        return self._contact(w + self._u_of_w, z)[0]

    def distance(self, taxel_v: FloatArray) -> FloatArray:
        """The largest of :meth:`components` per row, the same bits, column by column
        (no stacking: a live turn's few rows pay for each numpy call, not for its rows;
        |ĉ| as √(cx² + cy²) is what the 2-term einsum of :meth:`scored` adds)."""
        v = np.asarray(taxel_v, dtype=np.float64)
        w, z = self._wz(v)
        s = self.scales
        cx = cy = None
        if self.contact_gain is not None:
            cx, cy, z, _ = self._solve(w + self._u_of_w, z)
        out = np.sqrt(np.einsum("ij,ij->i", z, z)) / s[0]
        np.maximum(out, np.abs(w).max(axis=1) / s[1], out=out)
        np.maximum(out, (np.abs(v - self.taxel_centre) / self.taxel_half).max(axis=1) / s[2],
                   out=out)
        if cx is not None and cy is not None:
            np.maximum(out, np.sqrt(cx * cx + cy * cy) / s[3], out=out)
        return out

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


class GraspNovelty:
    """The contact score decided per grasp, not per sample (``flags.ood_per_grasp``).

    A sample's contact estimate ĉ errs by 0.3–0.5 mm rms (the reconstruction's misfit of
    its load), so near the limit it is that error that decides, sample by sample. While
    the finger is in contact (the gateway's contact detector) this pools each sample's
    information about c (bᵀb and bᵀz of :meth:`NoveltyCheck._contact_info`, which grow
    with the load²) over the contact so far, and scores the pooled estimate
    c̄ = (P + mean bᵀb)⁻¹ · mean bᵀz instead, P the prior's precision: one contact
    centre for the grasp, its samples weighted by their load², judged against the limit.
    At one steady load it is the per-sample estimate without its noise, shrunk by the
    prior as much (the card's limit was set for that estimate); a contact's light
    samples (its ramps) dilute the means, so c̄ is shrunk a little more than a firm
    sample's. The pool is reset when the
    contact releases (and when the finger's check changes). With ``band_mm`` > 0 the
    grasp's flag has hysteresis: set when |c̄| passes limit + band, cleared only below
    limit − band. Outside contact, and for checks without a contact model, the decision
    is the per-sample one.

    The state is per finger: the pooled sums, their count and the flag, carried across
    calls; the sums are sequential (``np.add.accumulate``), so the decision depends on
    the finger's samples before it only, not on how they were cut into calls.
    """

    def __init__(self, fingers: int, band_mm: float = 0.0) -> None:
        self.band_mm = float(band_mm)
        self.sums = np.zeros((fingers, 6))
        self.count = [0] * fingers  # samples pooled in the contact in progress (0: none)
        self.on = [False] * fingers  # the grasp's flag
        self.owner: list[int | None] = [None] * fingers  # id() of the check pooled for

    def flag(self, check: OodCheck, taxel_v: FloatArray, contact: npt.NDArray[np.bool_],
             finger: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """Out of distribution per row; ``contact`` and ``finger`` (index) per row."""
        if not isinstance(check, NoveltyCheck) or check.contact_gain is None:
            return np.asarray(check.distance(taxel_v) > check.threshold)
        comps, info = check.scored(taxel_v)
        assert info is not None
        hit = comps.max(axis=1) > check.threshold  # per sample (outside contact)
        contact = np.asarray(contact, bool)
        n = len(contact)
        fl = np.asarray(finger).tolist()
        ks = set(fl)
        if not contact.any() and all(self.count[k] == 0 for k in ks):
            return np.asarray(hit)  # no contact in progress nor starting: per sample
        p = check.contact_precision
        tr = info[:, 0] + info[:, 2]
        om = tr / (tr + 2.0 * p)  # a firm sample's weight 1, a light one's → 0
        weighted = np.column_stack([om, info * om[:, None]])
        pooled = np.zeros((n, 6))  # the weighted sums over the contact so far, per row
        banded = np.zeros(n, bool) if self.band_mm > 0.0 else None  # the grasps' flags
        for k in ks:
            rows = (np.arange(n) if len(ks) == 1
                    else np.flatnonzero(np.asarray(finger) == k))
            self._pool(k, check, weighted, rows, contact[rows], pooled, banded)
        if banded is not None:
            return np.asarray((comps[:, :-1].max(axis=1) > check.threshold) | np.where(
                contact, banded, comps[:, -1] > check.threshold))
        m = pooled[contact]
        w = m[:, 1:] / np.maximum(m[:, :1], 1e-300)  # the weighted means
        a, b, d = w[:, 0] + p, w[:, 1], w[:, 2] + p
        det = a * d - b * b
        cx, cy = (d * w[:, 3] - b * w[:, 4]) / det, (a * w[:, 4] - b * w[:, 3]) / det
        grasp = np.sqrt(cx * cx + cy * cy) / float(check.scales[-1]) > check.threshold
        other = comps[contact, :-1].max(axis=1) > check.threshold
        hit[contact] = other | grasp
        return np.asarray(hit)

    def _pool(self, k: int, check: NoveltyCheck, weighted: FloatArray,
              rows: npt.NDArray[np.intp], contact: npt.NDArray[np.bool_],
              pooled: FloatArray, banded: npt.NDArray[np.bool_] | None) -> None:
        """Finger ``k``'s rows: the running sums of each contact into ``pooled``, the
        state carried (and, with a band, each row's grasp flag into ``banded``)."""
        if self.owner[k] != id(check):
            self.owner[k], self.count[k], self.on[k] = id(check), 0, False
        if contact.all():
            runs = [(0, len(contact))]
        else:
            edges = np.flatnonzero(np.diff(np.concatenate([[0], contact.astype(np.int8),
                                                           [0]]))).tolist()
            runs = list(zip(edges[::2], edges[1::2], strict=True))
        for lo_i, hi_i in runs:
            if lo_i > 0 or self.count[k] == 0:  # a new contact: a new pool
                self.sums[k] = 0.0
                self.count[k], self.on[k] = 0, False
            r = rows[lo_i:hi_i]
            acc = np.add.accumulate(np.vstack([self.sums[k], weighted[r]]), axis=0)[1:]
            pooled[r] = acc
            self.sums[k] = acc[-1]
            self.count[k] += hi_i - lo_i
            if banded is not None:
                banded[r] = self._hysteresis(k, check, acc)
        if not contact[-1]:  # released: the next contact starts a new pool
            self.count[k], self.on[k] = 0, False

    def _hysteresis(self, k: int, check: NoveltyCheck, acc: FloatArray,
                    ) -> npt.NDArray[np.bool_]:
        """The grasp's flag per row of one contact run: the last crossing of limit ± band
        decides; none yet, the flag carried."""
        p = check.contact_precision
        scale = float(check.scales[-1])
        w = acc[:, 1:] / np.maximum(acc[:, :1], 1e-300)
        a, b, d = w[:, 0] + p, w[:, 1], w[:, 2] + p
        det = a * d - b * b
        cx, cy = (d * w[:, 3] - b * w[:, 4]) / det, (a * w[:, 4] - b * w[:, 3]) / det
        s = np.sqrt(cx * cx + cy * cy) / scale
        ev = np.where(s > check.threshold + self.band_mm / scale, 1,
                      np.where(s < check.threshold - self.band_mm / scale, -1, 0))
        last = np.maximum.accumulate(np.where(ev != 0, np.arange(len(ev)), -1))
        flag = np.where(last >= 0, ev[np.maximum(last, 0)] > 0, self.on[k])
        self.on[k] = bool(flag[-1])
        return np.asarray(flag)
