"""The contact detector: is the skin loaded?

Per sample, each taxel's load signal (baseline- and creep-recovery-subtracted volts, see
:mod:`.baseline`) is divided by that taxel's threshold θᵢ = max(``contact_on_v``,
``contact_sigma`` · σᵢ), σᵢ being the taxel's noise over the tare window. The sample's
*load ratio* is r = maxᵢ |Ṽᵢ| / θᵢ.

* **On** when r rises above 1 plus the level the last contact was released at, that
  level decaying with ``creep_slow_tau_s``: what the recovery model leaves unexplained
  right after a release, or noise on it, cannot start a contact; a new load, one
  threshold above it, does.
* **Off** when r falls below ``contact_off_ratio`` (hysteresis, so noise at the
  threshold does not chatter) **or** below ``contact_release_ratio`` × the contact's
  peak r. The second rule releases a large load as it is taken off, while its creep
  recovery (a few % of the load, seconds long) still reads far above the threshold.

The state is four floats per finger (on, peak, release level, release time) carried
across calls; the decision is a loop over plain floats per sample, so any cutting of the
stream gives the same contact.

A load that moves no taxel beyond its threshold is, to this detector, no load: with the
defaults (4 mV, about 0.1–0.3 N on the seed skin) it is below what the CNN resolves.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def thresholds(sigma: FloatArray, on_v: float, k_sigma: float) -> FloatArray:
    """θᵢ per taxel."""
    return np.maximum(on_v, k_sigma * np.asarray(sigma, dtype=np.float64))


def load_ratio(taxel_v: FloatArray, theta: FloatArray) -> FloatArray:
    """r per sample: the largest |Ṽᵢ|/θᵢ over the taxels ([N, n] → [N])."""
    return np.asarray(np.maximum.reduce(np.abs(taxel_v) / theta, axis=-1))


class ContactDetector:
    """Contact per sample from load ratios (see the module docstring), for ``fingers``
    fingers at once (each its own state)."""

    def __init__(self, off_ratio: float, release_ratio: float, rearm_tau_s: float,
                 hold_s: float, fingers: int = 1) -> None:
        self.off_ratio = off_ratio
        self.release_ratio = release_ratio
        self.rearm_tau_s = rearm_tau_s
        self.hold_s = hold_s
        self.on = [False] * fingers
        self.peak = [0.0] * fingers
        self.rearm = [0.0] * fingers  # the load ratio the last contact was released at
        self.t_release = [-math.inf] * fingers

    def run(self, t: list[float], ratio: list[float], finger: list[int],
            ) -> tuple[BoolArray, BoolArray, bool]:
        """(contact, held) per sample of ``finger``, and whether any is in contact;
        held: in contact or within ``hold_s`` after it."""
        on_, peak_, rearm_, t_rel_ = self.on, self.peak, self.rearm, self.t_release
        off_ratio, rel, tau, hold = self.off_ratio, self.release_ratio, self.rearm_tau_s, \
            self.hold_s
        contact = []
        held = []
        for ti, r, k in zip(t, ratio, finger, strict=True):
            on = on_[k]
            if on:
                peak = max(peak_[k], r)
                peak_[k] = peak
                if r < off_ratio or r < rel * peak:
                    on = on_[k] = False
                    rearm_[k], t_rel_[k] = r, ti
            else:
                rearm = rearm_[k]
                if r > 1.0 and (rearm <= 0.0 or
                                r > 1.0 + rearm * math.exp((t_rel_[k] - ti) / tau)):
                    on = on_[k] = True
                    peak_[k] = r
            contact.append(on)
            held.append(on or ti - t_rel_[k] < hold)
        return np.array(contact, dtype=bool), np.array(held, dtype=bool), True in contact
