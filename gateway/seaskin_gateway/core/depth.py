"""Depth (absolute pressure) history: what the pressure was at a sample's time, and
whether the skin is still equilibrating after a pressure change.

Each valid DEPTH reading is kept (a bounded history). A *pressure step* is declared
whenever the pressure has moved more than ``step_pa`` from the last step's pressure;
for ``settle_s`` after each step the skin's baseline is taken to be in its transient
(§3.4.2: after a pressure step the unloaded taxels take 10 s to 40 min to equilibrate).
Lookups are vectorised over sample times (``searchsorted``), so readings may be pushed
in any chunking as long as they come before the samples that need them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .types import DepthReading

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Seawater: Pa of hydrostatic pressure per metre of depth (ρ g, ρ = 1025 kg/m³).
PA_PER_M = 1025.0 * 9.80665
SURFACE_PA = 101_325.0
_HISTORY = 4096


def depth_m(pressure_pa: float) -> float:
    return max(0.0, (pressure_pa - SURFACE_PA) / PA_PER_M)


@dataclass(frozen=True)
class DepthAt:
    pressure_pa: FloatArray  # NaN where unknown (none recent, or sensor fault)
    fault: BoolArray  # the latest DEPTH frame reported a sensor fault
    transient: BoolArray  # within settle_s of a pressure step


class DepthTracker:
    def __init__(self, *, timeout_s: float = 1.0, step_pa: float = 5000.0,
                 settle_s: float = 10.0) -> None:
        self.timeout_s = timeout_s
        self.step_pa = step_pa
        self.settle_s = settle_s
        self._t: list[float] = []
        self._p: list[float] = []
        self._fault: list[bool] = []
        self._steps: list[float] = []
        self._ref: float | None = None
        self.last: DepthReading | None = None
        self._cache: tuple[FloatArray, FloatArray, BoolArray, FloatArray] | None = None

    def push(self, r: DepthReading) -> None:
        self.last = r
        self._cache = None
        self._t.append(r.timestamp)
        self._p.append(float(r.pressure_pa))
        self._fault.append(r.sensor_fault)
        if not r.sensor_fault:
            if self._ref is None:
                self._ref = float(r.pressure_pa)
            elif abs(r.pressure_pa - self._ref) > self.step_pa:
                self._ref = float(r.pressure_pa)
                self._steps.append(r.timestamp)
        if len(self._t) > 2 * _HISTORY:
            del self._t[:_HISTORY], self._p[:_HISTORY], self._fault[:_HISTORY]
        if len(self._steps) > 2 * _HISTORY:
            del self._steps[:_HISTORY]

    def at(self, t: FloatArray) -> DepthAt:
        n = t.shape[0]
        if not self._t:
            return DepthAt(np.full(n, np.nan), np.zeros(n, bool), np.zeros(n, bool))
        if self._cache is None:
            self._cache = (np.asarray(self._t), np.asarray(self._p), np.asarray(self._fault),
                           np.asarray(self._steps, dtype=np.float64))
        ts, ps, fs, st = self._cache
        i = np.searchsorted(ts, t, side="right") - 1
        have = i >= 0
        j = np.maximum(i, 0)
        fault = have & fs[j]
        fresh = have & (t - ts[j] <= self.timeout_s)
        p = np.where(fresh & ~fault, ps[j], np.nan)
        transient = np.zeros(n, bool)
        if st.shape[0]:
            k = np.searchsorted(st, t, side="right") - 1
            transient = (k >= 0) & (t - st[np.maximum(k, 0)] < self.settle_s)
        return DepthAt(p, fault, transient)

    def transient_now(self, t: float) -> bool:
        return bool(self._steps) and t - self._steps[-1] < self.settle_s
