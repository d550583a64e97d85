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
from collections import deque
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .gateway_config import FilterConfig

FloatArray = npt.NDArray[np.float64]
_SMALL = 4  # rows
_RESUM = 1024  # rows: the running sums are recomputed exactly this often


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

    State: the last ``n − 1`` inputs as plain rows and their column sums. A call of a
    few rows (a live turn) updates the sums row by row (recomputed exactly every
    :data:`_RESUM` rows, so rounding cannot accumulate); a longer call uses cumulative
    sums over [state, input]. Both give the window mean to rounding.
    """

    def __init__(self, n: int) -> None:
        self.n = max(1, n)
        self._rows: deque[list[float]] = deque(maxlen=self.n - 1 if self.n > 1 else 0)
        self._sum = [0.0, 0.0, 0.0, 0.0]
        self._since_resum = 0

    def apply(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        m = x.shape[0]
        if m == 0:
            return x.copy()
        if m <= _SMALL:
            return np.array(self._apply_rows(x.tolist()))
        rows = self._rows
        h = len(rows)
        full = np.concatenate([np.array(rows).reshape(h, x.shape[1]), x]) if h else x
        c = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(full, axis=0)])
        end = np.arange(h + 1, h + 1 + m)
        start = np.maximum(0, end - self.n)
        out = (c[end] - c[start]) / (end - start)[:, None]
        self._set_rows(full[full.shape[0] - min(full.shape[0], self.n - 1):].tolist())
        return np.asarray(out)

    def _apply_rows(self, xs: list[list[float]]) -> list[list[float]]:
        rows, s, keep = self._rows, self._sum, self.n - 1
        out = []
        for x in xs:
            k = len(rows) + 1
            out.append([(a + b) / k for a, b in zip(s, x, strict=True)])
            if keep:
                if len(rows) == keep:
                    old = rows[0]
                    s = [a - o + b for a, o, b in zip(s, old, x, strict=True)]
                else:
                    s = [a + b for a, b in zip(s, x, strict=True)]
                rows.append(x)
        self._sum = s
        self._since_resum += len(xs)
        if self._since_resum >= _RESUM:
            self._set_rows(list(rows))
        return out

    def _set_rows(self, rows: list[list[float]]) -> None:
        self._rows.clear()
        self._rows.extend(rows)
        self._sum = [math.fsum(col) for col in zip(*rows, strict=True)] if rows \
            else [0.0, 0.0, 0.0, 0.0]
        self._since_resum = 0

    def reset(self) -> None:
        self._set_rows([])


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
