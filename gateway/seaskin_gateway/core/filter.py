"""Wrench filters, chosen by config; the raw wrench is always kept beside the filtered one.

* ``moving_average`` (default): the mean of the last ``window_s`` of samples
  (``round(window_s · rate_hz)`` samples). The dissertation filtered with a "50 Hz
  moving average" at 500 Hz (§4.5.4.1); we read that as a 10-sample (20 ms) window,
  whose first spectral null is at 50 Hz. It delays by (N−1)/2 samples (9 ms).
* ``lowpass``: a first-order IIR low-pass with cut-off ``cutoff_hz`` at ``rate_hz``.
* ``none``: filtered = raw.

Filters are vectorised over a chunk and carry their state between chunks; one for all of a
pipeline's fingers, each finger's state its own.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .gateway_config import FilterConfig

FloatArray = npt.NDArray[np.float64]


class WrenchFilter(Protocol):
    def apply(self, x: FloatArray, finger: list[int] | None = None) -> FloatArray:
        """[N, 4] raw wrenches of fingers ``finger`` (None: all finger 0), each finger's
        in time order → [N, 4] filtered."""
        ...

    def reset(self) -> None: ...


class NoFilter:
    def __init__(self, fingers: int = 1) -> None:
        pass

    def apply(self, x: FloatArray, finger: list[int] | None = None) -> FloatArray:
        return np.array(x, dtype=np.float64)

    def reset(self) -> None:
        pass


def _ranks(finger: list[int], fingers: int) -> tuple[list[int], list[int]]:
    """Each row's index among its finger's rows, and each finger's count."""
    count = [0] * fingers
    rank = []
    for k in finger:
        rank.append(count[k])
        count[k] += 1
    return rank, count


class MovingAverage:
    """Mean of the last ``n`` inputs of each finger (fewer right after a reset).

    State per finger: its last ``n − 1`` inputs (zeros before the first) and how many
    there were. Each output is the sum of its own window added in one fixed order
    (oldest first), so any cutting of the input gives the same bits.
    """

    def __init__(self, n: int, fingers: int = 1) -> None:
        self.n = max(1, n)
        self.fingers = fingers
        self._rows: FloatArray = np.zeros((self.n - 1, fingers, 4))  # [input, finger, 4]
        self._seen = [0] * fingers  # inputs held in _rows, per finger

    def apply(self, x: FloatArray, finger: list[int] | None = None) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        m, n = x.shape[0], self.n
        if m == 0 or n == 1:
            return x.copy()
        seen = self._seen
        # full[i, k]: finger k's inputs, its last n − 1 before this call first
        if self.fingers == 1:
            full = np.concatenate((self._rows[:, 0], x))[:, None]
            span, count, fi, ri = m, [m], None, None
        else:
            fl = finger if finger is not None else [0] * m
            rank, count = _ranks(fl, self.fingers)
            span = max(count)
            full = np.zeros((n - 1 + span, self.fingers, 4))
            full[:n - 1] = self._rows
            fi = np.asarray(fl, dtype=np.intp)
            ri = np.asarray(rank, dtype=np.intp)
            full[n - 1 + ri, fi] = x
        # window sums: a finger's inputs j..j+n−1 added oldest first
        total = np.add(full[0:span], full[1:span + 1])
        add = np.add
        for j in range(2, n):
            add(total, full[j:j + span], out=total)
        if fi is None or ri is None:
            out = total[:, 0]
            self._rows = full[m:]
        else:
            out = total[ri, fi]
            rows = self._rows
            for k, c in enumerate(count):
                if c:
                    rows[:, k] = full[c:c + n - 1, k]
        if min(s for s, c in zip(seen, count, strict=True) if c) + 1 >= n:
            out /= n
        else:  # a finger's first inputs: the mean of those there are
            first = np.asarray(seen)[fi] + ri if fi is not None and ri is not None else \
                seen[0] + np.arange(m)
            out = np.asarray(out / np.minimum(first + 1, n)[:, None])
        self._seen = [min(s + c, n - 1) for s, c in zip(seen, count, strict=True)]
        return out

    def reset(self) -> None:
        self._rows = np.zeros((self.n - 1, self.fingers, 4))
        self._seen = [0] * self.fingers


class LowPass:
    """y[k] = y[k−1] + α (x[k] − y[k−1]) per finger, α = 1 − exp(−2π fc / fs)."""

    def __init__(self, cutoff_hz: float, rate_hz: float, fingers: int = 1) -> None:
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / rate_hz)
        self._y: list[FloatArray | None] = [None] * fingers

    def apply(self, x: FloatArray, finger: list[int] | None = None) -> FloatArray:
        x = np.asarray(x, dtype=np.float64)
        out = np.empty_like(x)
        ys, a = self._y, self.alpha
        for i in range(x.shape[0]):
            k = 0 if finger is None else finger[i]
            y = ys[k]
            if y is None:
                y = x[i]
            y = y + a * (x[i] - y)
            out[i] = ys[k] = y
        return out

    def reset(self) -> None:
        self._y = [None] * len(self._y)


def make_filter(cfg: FilterConfig, fingers: int = 1) -> WrenchFilter:
    if cfg.kind == "moving_average":
        return MovingAverage(cfg.window_samples, fingers)
    if cfg.kind == "lowpass":
        return LowPass(cfg.cutoff_hz, cfg.rate_hz, fingers)
    return NoFilter()
