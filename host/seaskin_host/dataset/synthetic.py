"""A small synthetic dataset with the shape of a real one, for tests and dry runs.

Not a skin model (the simulator is): a fixed random sensitivity matrix, a soft
saturation and noise, so that training code can be exercised in seconds.
"""

from __future__ import annotations

import numpy as np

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
