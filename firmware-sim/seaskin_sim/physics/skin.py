"""One simulated skin node: wrench, contact, pressure, temperature → ADC counts.

:class:`SkinModel` chains the pure pieces (mechanics, electronics) with the stateful
ones (hysteresis, creep, pressure and thermal equilibration, drift, noise). Feed it
time-major chunks of any length, in order; the result does not depend on the
chunking except for the noise draw order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from seaskin_gateway.core.types import CHANNELS_PER_NODE

from .dynamics import Creep, Play, PressureEquilibrium, ThermalLag
from .electronics import adc_counts, bridge_volts
from .mechanics import strain
from .params import REFERENCE_TEMPERATURE_C, SkinParams

FloatArray = npt.NDArray[np.float64]

#: The DBC's int24 scale (V per count) and full scale: 1.2 V / 2²³, 2²³ − 1.
VOLTS_PER_COUNT = 1.2 / 2**23
FULL_SCALE_COUNTS = 2**23 - 1


@dataclass(frozen=True)
class SkinResponse:
    """One chunk of a node's output, time-major."""

    counts: npt.NDArray[np.int32]  # (T, 8)
    saturated: npt.NDArray[np.bool_]  # (T, 8)
    volts: FloatArray  # (T, 8) amplifier output before the ADC
    strain: FloatArray  # (T, n_taxels) load-induced ΔR/R0


class SkinModel:
    """A stateful simulated skin node (see the module docstring)."""

    def __init__(self, params: SkinParams, rate_hz: float, seed: int,
                 volts_per_count: float = VOLTS_PER_COUNT,
                 full_scale: int = FULL_SCALE_COUNTS, noise: bool = True) -> None:
        self.params = params
        self.rate_hz = float(rate_hz)
        self.volts_per_count = volts_per_count
        self.full_scale = full_scale
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        self._play = Play(params.hysteresis)
        self._creep = Creep(params.creep_fractions, params.creep_tau_s, self.rate_hz)
        self._pressure = PressureEquilibrium()
        self._thermal = ThermalLag(params.thermal_tau_s)
        self._drift = np.zeros(CHANNELS_PER_NODE)
        self._channels = np.asarray(params.channels, dtype=np.intp)
        self._transient = np.asarray([t.pressure_transient for t in params.taxels])
        self._offset = np.asarray([t.bridge_offset for t in params.taxels])
        self._amp_offset = np.asarray(params.amp_offset_v[:CHANNELS_PER_NODE])

    def set_rate(self, rate_hz: float) -> None:
        """A new sample rate (SKIN_CMD set-rate): the filters keep their state."""
        self.rate_hz = float(rate_hz)
        self._creep.rate_hz = self.rate_hz

    def respond(self, t: npt.ArrayLike, wrench: npt.ArrayLike, contact_mm: npt.ArrayLike,
                pressure_kpa: npt.ArrayLike, water_c: npt.ArrayLike,
                stick: npt.ArrayLike | None = None) -> SkinResponse:
        """Counts for sample times ``t`` (T,) under ``wrench`` (T, 4: N, N, N, N·mm);
        ``stick`` (T, 3), optional: partial slip (:func:`.mechanics.stick_weights`)."""
        tt = np.asarray(t, dtype=np.float64)
        n = tt.shape[0]
        w = np.asarray(wrench, dtype=np.float64).reshape(n, 4)
        p = np.broadcast_to(np.asarray(pressure_kpa, dtype=np.float64), (n,))
        temp = np.broadcast_to(np.asarray(water_c, dtype=np.float64), (n,))
        loaded = self._creep(self._play(w))
        x_load = strain(self.params, loaded, contact_mm, stick)
        p_eq = self._pressure(tt, np.ascontiguousarray(p))
        x_press = (p - p_eq)[:, None] * self._transient[None, :]
        skin_c = self._thermal(tt, np.ascontiguousarray(temp))
        thermal = 1.0 + self.params.temperature_coeff * (skin_c - REFERENCE_TEMPERATURE_C)
        ratio = ((1.0 + self._offset)[None, :] * thermal[:, None]
                 * (1.0 + x_load) * (1.0 + x_press)) - 1.0
        taxel_v = self.params.amp_gain * bridge_volts(ratio, self.params.excitation_v)
        volts = np.zeros((n, CHANNELS_PER_NODE))
        volts[:, self._channels] = taxel_v
        volts += self._amp_offset[None, :]
        if self.noise:
            step = self.params.drift_v_per_sqrt_s * math.sqrt(1.0 / self.rate_hz)
            walk = np.cumsum(self._rng.normal(0.0, step, (n, CHANNELS_PER_NODE)), axis=0)
            volts += self._drift[None, :] + walk
            self._drift = self._drift + walk[-1]
            volts += self._rng.normal(0.0, self.params.noise_v, (n, CHANNELS_PER_NODE))
        counts, sat = adc_counts(volts, self.volts_per_count, self.full_scale)
        return SkinResponse(counts, sat, volts, x_load)
