"""The contact detector: is the skin loaded?

Per sample, each baseline-subtracted taxel voltage Ṽᵢ is divided by that taxel's
threshold θᵢ = max(``contact_on_v``, ``contact_sigma`` · σᵢ), σᵢ being the taxel's noise
(standard deviation over the tare window). The sample's *load ratio* is
r = maxᵢ |Ṽᵢ| / θᵢ. Contact starts when r > 1 and ends when r < ``contact_off_ratio``
(hysteresis, so noise at the threshold does not chatter). While in contact, and for
``release_s`` after it ends (the elastomer's creep recovery), the baseline is frozen.

A load that moves no taxel beyond its threshold is, to this detector, no load: with the
defaults (4 mV, about 0.1–0.3 N on the seed skin) it is below what the CNN resolves.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
_SMALL = 16  # samples


def thresholds(sigma: FloatArray, on_v: float, k_sigma: float) -> FloatArray:
    """θᵢ per taxel."""
    return np.maximum(on_v, k_sigma * np.asarray(sigma, dtype=np.float64))


def load_ratio(taxel_v: FloatArray, theta: FloatArray) -> FloatArray:
    """r per sample: the largest |Ṽᵢ|/θᵢ over the taxels ([N, n] → [N])."""
    if taxel_v.shape[0] == 0:
        return np.zeros(0)
    return np.asarray(np.maximum.reduce(np.abs(taxel_v) / theta, axis=-1), dtype=np.float64)


def hysteresis(ratio: FloatArray, off_ratio: float, start: bool) -> BoolArray:
    """Contact per sample: on above 1, off below ``off_ratio``, else the previous state."""
    n = ratio.shape[0]
    if n <= _SMALL:  # a live turn: a loop over plain floats is cheaper than numpy's calls
        return np.array(hysteresis_rows(ratio.tolist(), off_ratio, start), dtype=bool)
    state = np.full(n, -1, dtype=np.int8)
    state[ratio < off_ratio] = 0
    state[ratio > 1.0] = 1
    idx = np.where(state >= 0, np.arange(n), -1)
    last = np.maximum.accumulate(idx) if n else idx
    prev = np.int8(1 if start else 0)
    out = np.where(last >= 0, state[np.maximum(last, 0)], prev)
    return np.asarray(out == 1)


def frozen_mask(t: FloatArray, contact: BoolArray, last_contact_t: float,
                release_s: float) -> tuple[BoolArray, float]:
    """Samples whose baseline must not move (contact, or within ``release_s`` after it).

    Returns the mask and the updated time of the last contact sample.
    """
    n = t.shape[0]
    if n <= _SMALL:
        held, last_c = frozen_rows(t.tolist(), contact.tolist(), last_contact_t, release_s)
        return np.array(held, dtype=bool), last_c
    ct = np.where(contact, t, -np.inf)
    last = np.maximum.accumulate(np.concatenate([[last_contact_t], ct]))[1:] if n else ct
    frozen = contact | (t - last < release_s)
    new_last = float(last[-1]) if n else last_contact_t
    return np.asarray(frozen), new_last


def hysteresis_rows(ratio: list[float], off_ratio: float, start: bool) -> list[bool]:
    """:func:`hysteresis` over plain floats (a few samples)."""
    states: list[bool] = []
    on = start
    for r in ratio:
        on = True if r > 1.0 else False if r < off_ratio else on
        states.append(on)
    return states


def frozen_rows(t: list[float], contact: list[bool], last_contact_t: float,
                release_s: float) -> tuple[list[bool], float]:
    """:func:`frozen_mask` over plain values (a few samples)."""
    last = last_contact_t
    held: list[bool] = []
    for ti, ci in zip(t, contact, strict=True):
        if ci:
            last = max(last, ti)
        held.append(ci or ti - last < release_s)
    return held, last
