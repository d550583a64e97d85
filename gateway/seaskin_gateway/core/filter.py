"""Wrench filters, chosen by config; the raw wrench is always kept beside the filtered one.

* ``moving_average`` (default): the mean of the last ``window_s`` of samples
  (``round(window_s · rate_hz)`` samples). The dissertation filtered with a "50 Hz
  moving average" at 500 Hz (§4.5.4.1); we read that as a 10-sample (20 ms) window,
  whose first spectral null is at 50 Hz. It delays by (N−1)/2 samples (9 ms).
* ``lowpass``: a first-order IIR low-pass with cut-off ``cutoff_hz`` at ``rate_hz``.
* ``none``: filtered = raw.

Filters are vectorised over a chunk and carry their state between chunks; one per finger.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .gateway_config import FilterConfig

FloatArray = npt.NDArray[np.float64]


class WrenchFilter(Protocol):
    def apply(self, x: FloatArray) -> FloatArray:
        """[N, 4] raw wrenches in time order → [N, 4] filtered."""
        ...

    def reset(self) -> None: ...


class NoFilter:
    def apply(self, x: FloatArray) -> FloatArray:
        return np.array(x, dtype=np.float64)

    def reset(self) -> None:
        pass


class MovingAverage:
    """Mean of the last ``n`` inputs (fewer right after a reset).

    State: the last ``n − 1`` inputs (zeros before the first) and how many there were.
    Each output is the sum of its own window added in one fixed order (oldest first), so
    any cutting of the input gives the same bits.
    """

    def __init__(self, n: int) -> None:
        self.n = max(1, n)
        self._rows: FloatArray = np.zeros((self.n - 1, 4))
        self._seen = 0  # inputs held in _rows (the rest are the zeros before the first)

    def apply(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        m = x.shape[0]
        if m == 0:
            return x.copy()
        full = np.concatenate((self._rows, x))
        if self.n == 1:
            return full
        total = np.add(full[0:m], full[1:m + 1])
        add = np.add
        for j in range(2, self.n):
            add(total, full[j:j + m], out=total)
        seen = self._seen
        self._seen = min(seen + m, self.n - 1)
        self._rows = full[m:]
        if seen + 1 >= self.n:
            total /= self.n
            return total
        return np.asarray(total / np.minimum(np.arange(seen + 1, seen + 1 + m), self.n)[:, None])

    def reset(self) -> None:
        self._rows = np.zeros((self.n - 1, 4))
        self._seen = 0


class LowPass:
    """y[k] = y[k−1] + α (x[k] − y[k−1]), α = 1 − exp(−2π fc / fs)."""

    def __init__(self, cutoff_hz: float, rate_hz: float) -> None:
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / rate_hz)
        self._y: FloatArray | None = None

    def apply(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        out = np.empty_like(x)
        y = self._y if self._y is not None else (x[0] if x.shape[0] else None)
        a = self.alpha
        for i in range(x.shape[0]):
            y = y + a * (x[i] - y)
            out[i] = y
        self._y = None if y is None else np.asarray(y)
        return out

    def reset(self) -> None:
        self._y = None


def make_filter(cfg: FilterConfig) -> WrenchFilter:
    if cfg.kind == "moving_average":
        return MovingAverage(cfg.window_samples)
    if cfg.kind == "lowpass":
        return LowPass(cfg.cutoff_hz, cfg.rate_hz)
    return NoFilter()
