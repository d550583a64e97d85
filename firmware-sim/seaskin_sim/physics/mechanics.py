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


def _softknee(x: FloatArray, knee: float, ratio: float, width: float = 3.0) -> FloatArray:
    """x above ``knee``; below it the slope becomes ``ratio`` (smooth over ``width``)."""
    if ratio == 1.0:
        return x
    # Below the knee the line continues with slope ``ratio``: x + (1-r)·softplus(knee-x),
    # shifted so that f(0) = 0.
    def softplus(z: FloatArray | float) -> FloatArray:
        return width * np.logaddexp(0.0, np.asarray(z) / width)

    return x + (1.0 - ratio) * (softplus(knee - x) - softplus(knee))


def strain(params: SkinParams, wrench: npt.ArrayLike, contact_mm: npt.ArrayLike,
           ) -> FloatArray:
    """ΔR/R0 of every taxel (T, n_taxels) for wrenches (T, 4) = (fx, fy, fz N, τz N·mm).

    ``contact_mm`` (T, 2) or (2,) is the contact centre in the skin frame.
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
