"""A small synthetic dataset with the shape of a real one, for tests and dry runs.

Not a skin model (the simulator is): a fixed random sensitivity matrix, a soft
saturation and noise, so that training code can be exercised in seconds.
"""

from __future__ import annotations

import numpy as np

from .build import Reference, TaxelSeries
from .store import Dataset

LOAD_RANGES = ((-5.0, 5.0), (-5.0, 5.0), (0.0, 10.0), (-0.03, 0.03))  # §4.5.4.1


def random_loads(n: int, rng: np.random.Generator) -> np.ndarray:
    lo = np.array([r[0] for r in LOAD_RANGES])
    hi = np.array([r[1] for r in LOAD_RANGES])
    return lo + (hi - lo) * rng.random((n, 4))


def synthetic_dataset(loads: int = 60, per_load: int = 40, seed: int = 0,
                      taxel_names: tuple[str, ...] = ("N1", "N2", "L", "R", "L'", "R'", "D"),
                      noise_v: float = 2e-4) -> Dataset:
    rng = np.random.default_rng(seed)
    wrench = random_loads(loads, rng)
    scale = np.array([5.0, 5.0, 10.0, 0.03])
    sens = np.random.default_rng(1234).normal(0.0, 0.05, (4, len(taxel_names)))
    clean = np.tanh((wrench / scale) @ sens * 4.0) * 0.25
    rows = np.repeat(np.arange(loads), per_load)
    taxel_v = clean[rows] + rng.normal(0.0, noise_v, (len(rows), len(taxel_names)))
    ref = wrench[rows] + rng.normal(0.0, 0.002, (len(rows), 4)) * scale
    t: np.ndarray = rows * 4.0 + np.tile(np.arange(per_load) / 500.0, loads)
    return Dataset(taxel_v, ref, rows.astype(np.int64), t.astype(np.float64), taxel_names,
                   {"source": {"synthetic": {"loads": loads, "seed": seed}}})


def synthetic_traces(loads: int = 8, rate_hz: float = 500.0, seed: int = 0,
                     creep_tau_s: float = 0.25, creep_fraction: float = 0.06,
                     hold_s: float = 2.0, ramp_s: float = 0.5, rest_s: float = 0.6,
                     ) -> tuple[TaxelSeries, Reference, np.ndarray]:
    """Time series of a testbed run: baseline → ramp → hold → ramp-down per load.

    Taxels respond linearly with first-order creep (``creep_fraction`` arriving with
    ``creep_tau_s``) on top of a per-taxel offset; returns (taxels, reference, loads).
    """
    rng = np.random.default_rng(seed)
    wrench = random_loads(loads, rng)
    period = rest_s + 2 * ramp_s + hold_s
    n = round((loads * period + rest_s) * rate_hz)
    t = np.arange(n) / rate_hz  # BLF cannot hold small non-zero epoch starts: begin at 0
    env = np.zeros((n, loads))
    tl = t - t[0]
    for k in range(loads):
        s = tl - rest_s - k * period
        env[:, k] = np.clip(np.minimum(s / ramp_s, (2 * ramp_s + hold_s - s) / ramp_s), 0, 1)
    ref = env @ wrench
    sens = np.random.default_rng(99).normal(0.0, 0.02, (4, 7)) / np.array([[5], [5], [10], [0.03]])
    fast = ref @ sens
    alpha = 1.0 - np.exp(-1.0 / (creep_tau_s * rate_hz))
    slow = np.zeros_like(fast)
    for i in range(1, n):
        slow[i] = slow[i - 1] + alpha * (fast[i] - slow[i - 1])
    taxel_v = 0.1 + (1 - creep_fraction) * fast + creep_fraction * slow
    taxel_v = taxel_v + rng.normal(0.0, 2e-5, taxel_v.shape)
    ref_noisy = ref + rng.normal(0.0, 1e-3, ref.shape) * np.array([5, 5, 10, 0.03])
    series = TaxelSeries(t, taxel_v, np.zeros(taxel_v.shape, bool), "synthetic")
    return series, Reference(t.copy(), ref_noisy, "synthetic"), wrench
