"""Keyframed signals: values at times, eased between them (vectorised evaluation)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def smoothstep(u: FloatArray) -> FloatArray:
    """0 → 1 with zero slope at both ends (how a stage ramps a load)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class Track:
    """A (K,) time grid and (K, D) values; ``ease``: smoothstep, else linear.

    Before the first key the first value holds, after the last the last; a
    ``period`` repeats the track (a stream that runs longer than one cycle).
    """

    times: FloatArray
    values: FloatArray
    ease: bool = True
    period: float | None = None

    @staticmethod
    def of(keys: Sequence[tuple[float, Sequence[float]]], ease: bool = True,
           period: float | None = None) -> Track:
        times = np.asarray([k[0] for k in keys], dtype=np.float64)
        if np.any(np.diff(times) < 0):
            raise ValueError("track times must not decrease")
        values = np.asarray([list(k[1]) for k in keys], dtype=np.float64)
        return Track(times, values, ease, period)

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def __call__(self, t: npt.ArrayLike) -> FloatArray:
        tt = np.asarray(t, dtype=np.float64)
        if self.period:
            tt = self.times[0] + np.mod(tt - self.times[0], self.period)
        k = np.searchsorted(self.times, tt, side="right")
        k0 = np.clip(k - 1, 0, len(self.times) - 1)
        k1 = np.clip(k, 0, len(self.times) - 1)
        t0, t1 = self.times[k0], self.times[k1]
        span = np.where(t1 > t0, t1 - t0, 1.0)
        u = np.where(t1 > t0, (tt - t0) / span, 0.0)
        if self.ease:
            u = smoothstep(u)
        return self.values[k0] + (self.values[k1] - self.values[k0]) * u[:, None]
