"""The dissertation's simulation protocol (§2.4.2, eq. 2.18–2.21).

Axes are the first two columns of ``Rx Ry Rz`` with uniform angles (eq. 2.18), joint
angles θ1 ~ U(−l1, l1), θ2 ~ U(0, l2) (eq. 2.19), observations ``s_k = log(e^{w1θ1}
e^{w2θ2}) + ε_k`` (eq. 2.21) with |ε| ~ U(0, max) along the first column of another
eq.-2.18 matrix. ``F_k = exp(s_k)`` is what an estimator sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import so3

L1_DEG = 30.0
L2_DEG = 135.0
N_SAMPLES = 2000


@dataclass(frozen=True)
class Dataset:
    rotations: NDArray[np.float64]  # N×3×3 observed F_k
    axes: NDArray[np.float64]  # dof×3 ground truth
    angles: NDArray[np.float64]  # N×dof ground truth (rad)
    noise_max_deg: float

    @property
    def dof(self) -> int:
        return int(self.axes.shape[0])


def _rxyz(rng: np.random.Generator, size: int | None = None) -> NDArray[np.float64]:
    ang = rng.uniform(0.0, 2 * np.pi, size=(1 if size is None else size, 3))
    ex, ey, ez = np.eye(3)
    r = so3.exp(ex * ang[:, :1]) @ so3.exp(ey * ang[:, 1:2]) @ so3.exp(ez * ang[:, 2:3])
    return r[0] if size is None else r


def random_axes(rng: np.random.Generator, separation_deg: float | None = None
                ) -> NDArray[np.float64]:
    """Two unit axes: orthogonal as eq. 2.18, or ``separation_deg`` apart in their plane."""
    r = _rxyz(rng)
    w1, w2 = r[:, 0], r[:, 1]
    if separation_deg is not None:
        a = np.radians(separation_deg)
        w2 = np.cos(a) * w1 + np.sin(a) * w2
    return np.stack([w1, w2])


def noise_vectors(rng: np.random.Generator, n: int, max_deg: float) -> NDArray[np.float64]:
    """ε_k of eq. 2.21: magnitude U(0, max), direction a random eq.-2.18 first column."""
    if max_deg <= 0:
        return np.zeros((n, 3))
    mag = np.radians(rng.uniform(0.0, max_deg, size=n))
    return _rxyz(rng, n)[:, :, 0] * mag[:, None]


def simulate(rng: np.random.Generator, *, dof: int = 2, n: int = N_SAMPLES,
             noise_max_deg: float = 0.0, separation_deg: float | None = None,
             l1_deg: float = L1_DEG, l2_deg: float = L2_DEG) -> Dataset:
    """One dataset of the §2.4.2 protocol (1-DOF: θ2 = 0 and only w1 is reported)."""
    axes = random_axes(rng, separation_deg)
    t1 = np.radians(rng.uniform(-l1_deg, l1_deg, size=n))
    t2 = np.radians(rng.uniform(0.0, l2_deg, size=n)) if dof == 2 else np.zeros(n)
    f = so3.log(so3.exp(axes[0] * t1[:, None]) @ so3.exp(axes[1] * t2[:, None]))
    s = f + noise_vectors(rng, n, noise_max_deg)
    angles = np.stack([t1, t2], 1) if dof == 2 else t1[:, None]
    return Dataset(so3.exp(s), axes[:dof], angles, noise_max_deg)


def compose(axes: NDArray[np.float64], angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Forward kinematics ``exp([w1]θ1) exp([w2]θ2)`` (or ``exp([w1]θ1)``) per sample."""
    out = so3.exp(axes[0] * angles[:, :1])
    for i in range(1, axes.shape[0]):
        out = out @ so3.exp(axes[i] * angles[:, i:i + 1])
    return out
