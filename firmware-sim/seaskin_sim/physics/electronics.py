"""Quarter Wheatstone bridge → AD620 amplifier → 24-bit ADC (§4.5.2), vectorised.

A taxel of resistance R0·ρ in a quarter bridge with three R0 completion resistors,
excited at V_ex, gives V = V_ex·(ρ − 1)/(2(ρ + 1)) — linear (V_ex·x/4) only for small
x = ρ − 1, so large loads compress. The amplifier multiplies by its gain and adds its
offset, drift and noise; the ADC quantises to int24 counts of 1.2 V/2²³ (the DBC's
scale) and clips at full scale, where the frame's saturation bit is set.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def bridge_volts(ratio_minus_one: FloatArray, excitation_v: float) -> FloatArray:
    """Quarter-bridge output for taxel resistance ratios ρ = 1 + x (x > −1)."""
    x = np.maximum(ratio_minus_one, -0.99)
    return excitation_v * x / (2.0 * (2.0 + x))


def adc_counts(volts: FloatArray, volts_per_count: float, full_scale: int,
               ) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.bool_]]:
    """Quantise to int24 two's-complement counts; saturate (and flag) at full scale."""
    counts = np.rint(volts / volts_per_count)
    lo, hi = -full_scale - 1, full_scale
    sat = (counts >= hi) | (counts <= lo)
    return np.clip(counts, lo, hi).astype(np.int32), sat
