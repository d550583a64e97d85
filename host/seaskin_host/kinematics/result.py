"""The value every estimator returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


def canonical_signs(axes: NDArray[np.float64], angles: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Axes are lines: flip each (with its joint angle) so its mean joint angle is ≥ 0."""
    flip = np.where(np.mean(angles, axis=0) < 0, -1.0, 1.0)
    return axes * flip[:, None], angles * flip[None, :]


@dataclass(frozen=True)
class AxisEstimate:
    """Estimated joint axes of ``F = exp([w1]θ1) exp([w2]θ2)`` (or ``exp([w1]θ)``).

    ``axes`` is dof×3, unit vectors in the proximal frame, w1 first (the proximal joint),
    each signed so that its mean joint angle is ≥ 0 (:func:`canonical_signs`);
    ``angles`` is N×dof joint angles in radians; ``seconds`` the fit's wall time.
    """

    axes: NDArray[np.float64]
    angles: NDArray[np.float64]
    method: str
    iterations: int
    seconds: float
    cost: float
    details: dict[str, float | int | str] = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return int(self.axes.shape[0])

    def to_json(self) -> dict[str, object]:
        return {"axes": [[float(x) for x in a] for a in self.axes],
                "method": self.method, "dof": self.dof, "iterations": self.iterations,
                "seconds": self.seconds, "cost": self.cost, "samples": len(self.angles),
                **{k: v for k, v in self.details.items()}}
