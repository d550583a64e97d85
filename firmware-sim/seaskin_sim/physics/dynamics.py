"""Time behaviour: elastomer creep and hysteresis, pressure and thermal equilibration.

Each is a small stateful filter over time-major arrays, processing any chunking of a
signal to the same result (state carries across calls), so a file scenario (one big
chunk) and a live stream (2 ms chunks) produce the same physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .params import EQUILIBRATION_HIGH, EQUILIBRATION_LOW

FloatArray = npt.NDArray[np.float64]


def first_order_lag(x: FloatArray, alpha: float, state: npt.ArrayLike,
                    ) -> tuple[FloatArray, FloatArray]:
    """y[k] = y[k-1] + alpha·(x[k] − y[k-1]) along axis 0, from ``state`` (the last y).

    Vectorised in blocks: within a block y[k] = aᵏ·(a·y₋₁ + α·Σⱼ a⁻ʲ x[j]) with
    a = 1 − alpha, the block short enough that a⁻ᴮ stays far from overflow.
    """
    x = np.asarray(x, dtype=np.float64)
    y_prev = np.array(state, dtype=np.float64, copy=True)
    a = 1.0 - alpha
    if a <= 0.0:
        return x.copy(), x[-1].copy()
    block = max(1, min(x.shape[0], int(30.0 / -math.log(a))))
    out = np.empty_like(x)
    powers = a ** np.arange(block, dtype=np.float64)
    inv = 1.0 / powers
    extra = (slice(None),) + (None,) * (x.ndim - 1)
    for start in range(0, x.shape[0], block):
        seg = x[start:start + block]
        m = seg.shape[0]
        acc = np.cumsum(alpha * seg * inv[:m][extra], axis=0)
        ys = powers[:m][extra] * (a * y_prev + acc)
        out[start:start + m] = ys
        y_prev = ys[-1]
    return out, y_prev


@dataclass
class Creep:
    """Prony-series viscoelastic creep: the skin's deformation under a load arrives
    partly at once and partly with time constants ``taus`` (fractions ``fractions``)."""

    fractions: tuple[float, ...]
    taus: tuple[float, ...]
    rate_hz: float
    _states: list[FloatArray] = field(default_factory=list)

    def __call__(self, x: FloatArray) -> FloatArray:
        if not self._states:
            self._states = [x[0].copy() for _ in self.taus]
        out = (1.0 - sum(self.fractions)) * x
        for j, (a, tau) in enumerate(zip(self.fractions, self.taus, strict=True)):
            alpha = 1.0 - math.exp(-1.0 / (tau * self.rate_hz))
            y, self._states[j] = first_order_lag(x, alpha, self._states[j])
            out = out + a * y
        return out


@dataclass
class Play:
    """Rate-independent hysteresis: a play operator whose half-width is ``eta``·|x|.

    The output follows the input only once it has moved ``eta``·|x| past it, so a loaded
    skin reads lower on the way up than on the way down at the same load; zero load
    always reads zero (the width vanishes there), so no residual survives a release.
    """

    eta: float
    _state: list[float] | None = None

    def __call__(self, x: FloatArray) -> FloatArray:
        if self.eta <= 0.0:
            return x
        cols = x.shape[1]
        state = self._state if self._state is not None else [0.0] * cols
        out = np.empty_like(x)
        eta = self.eta
        for j in range(cols):
            y = state[j]
            col = x[:, j].tolist()
            res = [0.0] * len(col)
            for k, v in enumerate(col):
                h = eta * (v if v >= 0.0 else -v)
                if v - h > y:
                    y = v - h
                elif v + h < y:
                    y = v + h
                res[k] = y
            out[:, j] = res
            state[j] = y
        self._state = state
        return out


def equilibration_tau_s(pressure_kpa: npt.ArrayLike) -> FloatArray:
    """Time constant (s) of the baseline's recovery after a pressure step (§3.4.2).

    Equilibration (≈ 4 τ) is 10 s at 103 kPa and 40 min at 830 kPa, log-linear between
    and clamped outside the measured range.
    """
    (p0, t0), (p1, t1) = EQUILIBRATION_LOW, EQUILIBRATION_HIGH
    p = np.clip(np.asarray(pressure_kpa, dtype=np.float64), p0, p1)
    frac = (p - p0) / (p1 - p0)
    return np.exp(math.log(t0) + frac * (math.log(t1) - math.log(t0))) / 4.0


@dataclass
class PressureEquilibrium:
    """The pressure the skin has equilibrated to, relaxing toward the actual one.

    The baseline transient is proportional to (actual − equilibrated); it vanishes at
    equilibrium, so the settled baseline is the same at every pressure (Fig. 3.5a).
    Stepped at ``step_s`` (the relaxation is minutes long) and interpolated.
    """

    step_s: float = 0.05
    _p_eq: float | None = None
    _t_last: float | None = None

    def __call__(self, t: FloatArray, pressure_kpa: FloatArray) -> FloatArray:
        if self._p_eq is None or self._t_last is None:
            self._p_eq = float(pressure_kpa[0])
            self._t_last = float(t[0])
        # fast path: already equilibrated at a constant pressure
        if np.all(pressure_kpa == self._p_eq):
            self._t_last = float(t[-1])
            return np.full_like(t, self._p_eq)
        grid = np.arange(self._t_last, float(t[-1]) + self.step_s, self.step_s)
        p_grid = np.interp(grid, t, pressure_kpa)
        taus = equilibration_tau_s(p_grid).tolist()
        eq = [0.0] * len(grid)
        x = self._p_eq
        prev = self._t_last
        for k, (tk, pk, tau) in enumerate(zip(grid.tolist(), p_grid.tolist(), taus,
                                              strict=True)):
            dt = tk - prev
            x += (pk - x) * (1.0 - math.exp(-dt / tau))
            eq[k] = x
            prev = tk
        self._p_eq = x
        self._t_last = prev
        return np.interp(t, grid, np.asarray(eq))


@dataclass
class ThermalLag:
    """The skin's temperature, lagging the water's with time constant ``tau_s``."""

    tau_s: float
    _temp: float | None = None
    _t_last: float | None = None

    def __call__(self, t: FloatArray, water_c: FloatArray) -> FloatArray:
        if self._temp is None or self._t_last is None:
            self._temp = float(water_c[0])
            self._t_last = float(t[0])
        if np.all(water_c == self._temp):
            self._t_last = float(t[-1])
            return np.full_like(t, self._temp)
        dt = float(np.median(np.diff(t))) if len(t) > 1 else max(float(t[0]) - self._t_last,
                                                                  1e-3)
        alpha = 1.0 - math.exp(-max(dt, 1e-6) / self.tau_s)
        y, last = first_order_lag(water_c, alpha, np.asarray(self._temp))
        self._temp = float(last)
        self._t_last = float(t[-1])
        return np.asarray(y)
