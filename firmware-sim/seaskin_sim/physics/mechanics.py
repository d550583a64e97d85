"""Wrench at the contact → each taxel's relative resistance change ΔR/R0 (pure).

The deformation at a taxel follows the dissertation's projections:

* force (eq. 4.1–4.4): the in-plane force projected on the taxel's s1 and s2 axes;
  the normal force on n;
* torque about the normal (eq. 4.5–4.9): a deformation along ẑ × d, d the taxel's
  vector from the contact centre, projected on s1 and s2;

then adds what §4.6 measured and the ideal model misses: proximity weighting (the
skin is one compliant body), signed s1 response softer in compression, unsigned s2
response (Fig. 4.2c/d), shear taxels' response to normal load (§4.4.2.1), normal
taxels' response to planar shear and torque (§4.4.1.1, §4.6.1.2, N2's knee at
−20 N·mm), elastomer saturation/stiffening and a small cross-talk of every load on
every taxel (Fig. 4.7). Units: forces N, torque N·mm, positions mm. fz > 0 presses
into the skin.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.types import TaxelKind

from .params import SkinParams

FloatArray = npt.NDArray[np.float64]

#: Stick-zone concentration of the tangential traction (partial slip, see
#: :func:`stick_weights`): gain κ and near-field length h (mm, ~ the 4 mm skin).
STICK_GAIN = 1.5
STICK_NEAR_MM = 4.0


def _softknee(x: FloatArray, knee: float, ratio: float, width: float = 3.0) -> FloatArray:
    """x above ``knee``; below it the slope becomes ``ratio`` (smooth over ``width``)."""
    if ratio == 1.0:
        return x
    # Below the knee the line continues with slope ``ratio``: x + (1-r)·softplus(knee-x),
    # shifted so that f(0) = 0.
    def softplus(z: FloatArray | float) -> FloatArray:
        return width * np.logaddexp(0.0, np.asarray(z) / width)

    return x + (1.0 - ratio) * (softplus(knee - x) - softplus(knee))


def stick_weights(params: SkinParams, stick: npt.ArrayLike) -> FloatArray:
    """Per-shear-taxel weights (T, n_taxels; 1 for normal taxels) of the in-plane load
    under partial slip.

    ``stick`` (T, 3) is (ρ, zx, zy): ρ = 1 − c/a (0 stuck … 1 at the onset of gross
    slip) and the stick zone's centre z (mm, skin frame). As slip spreads in from the
    patch edge, the slipping annulus carries only μ·p and the rest of the tangential
    load concentrates on the shrinking stick zone (Cattaneo–Mindlin); the normal
    pressure does not change. The shear taxels nearest the stick zone are stretched
    more, the others less: w_i = 1 + κ·ρ·(P_i − P̄), P_i = 1/(1 + |x_i − z|²/h²) and
    P̄ its mean over the shear taxels (the weights redistribute, their sum is kept).
    """
    st = np.asarray(stick, dtype=np.float64).reshape(-1, 3)
    out = np.ones((st.shape[0], len(params.taxels)))
    shear = [i for i, t in enumerate(params.taxels) if t.kind is TaxelKind.SHEAR]
    if not shear:
        return out
    h2 = STICK_NEAR_MM ** 2
    near = np.empty((st.shape[0], len(shear)))
    for j, i in enumerate(shear):
        px, py = params.taxels[i].position_mm
        near[:, j] = 1.0 / (1.0 + ((px - st[:, 1]) ** 2 + (py - st[:, 2]) ** 2) / h2)
    rho = np.clip(st[:, 0], 0.0, 1.0)
    w = 1.0 + STICK_GAIN * rho[:, None] * (near - near.mean(axis=1, keepdims=True))
    out[:, shear] = w
    return out


def strain(params: SkinParams, wrench: npt.ArrayLike, contact_mm: npt.ArrayLike,
           stick: npt.ArrayLike | None = None) -> FloatArray:
    """ΔR/R0 of every taxel (T, n_taxels) for wrenches (T, 4) = (fx, fy, fz N, τz N·mm).

    ``contact_mm`` (T, 2) or (2,) is the contact centre in the skin frame; ``stick``
    (T, 3), optional, the partial-slip concentration of :func:`stick_weights`.
    """
    w = np.asarray(wrench, dtype=np.float64)
    fx, fy, fz, tz = w[:, 0], w[:, 1], w[:, 2], w[:, 3]
    c = np.broadcast_to(np.asarray(contact_mm, dtype=np.float64), (w.shape[0], 2))
    out = np.empty((w.shape[0], len(params.taxels)))
    lam2 = params.decay_mm ** 2
    rt2 = params.torsion_mm ** 2
    xs = params.shear_saturation_n
    f0 = params.normal_stiffening_n
    a0 = params.secondary_knee_n
    # The normal load compresses; a pull (fz < 0) only stretches the skin linearly.
    fz_c = np.where(fz > 0.0, f0 * np.log1p(np.maximum(fz, 0.0) / f0), fz)
    wst = None if stick is None else stick_weights(params, stick)
    for i, t in enumerate(params.taxels):
        dx = t.position_mm[0] - c[:, 0]
        dy = t.position_mm[1] - c[:, 1]
        prox = 1.0 / (1.0 + (dx * dx + dy * dy) / lam2)
        xt = t.crosstalk
        cross = xt[0] * fx + xt[1] * fy + xt[2] * fz + xt[3] * tz / 10.0
        if t.kind is TaxelKind.SHEAR:
            s1x, s1y = t.s1
            s2x, s2y = -s1y, s1x  # s2 = n × s1
            # in-plane deformation: force plus torsion τ (ẑ × d) / R_t², eq. 4.1–4.9
            ux = prox * (fx - tz * dy / rt2)
            uy = prox * (fy + tz * dx / rt2)
            if wst is not None:
                ux, uy = ux * wst[:, i], uy * wst[:, i]
            a1 = ux * s1x + uy * s1y
            a2 = ux * s2x + uy * s2y
            a1 = xs * np.tanh(a1 / xs)
            signed = np.where(a1 >= 0.0, a1, t.compression * a1)
            unsigned = t.secondary * a2 * a2 / (np.abs(a2) + a0)
            out[:, i] = (t.gain * (signed + unsigned)
                         + t.normal_coupling * prox * fz_c + cross)
        else:
            press = t.gain * prox * fz_c
            shear = prox * (t.shear_coupling[0] * fx + t.shear_coupling[1] * fy)
            twist = t.torque_gain * prox * _softknee(tz, t.torque_knee, t.torque_knee_ratio)
            out[:, i] = press + shear + twist + cross
    return out
