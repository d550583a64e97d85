"""The dissertation's performance metrics (§2.4.1) over batches with different true axes.

Each estimate is expressed in its dataset's joint frame (w1, the part of w2 ⊥ w1, their
cross product), sign-aligned with the truth, so that estimates of different random
joints can be pooled: ``bias`` is the angle between the mean estimated axis and the true
one in that frame, ``std`` is ``sqrt(Σ err² / (B − 1))`` as printed in §2.4.1 (an RMS
about the truth), ``outliers`` counts errors above 15° (Table 2.3's criterion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import so3

Array = NDArray[np.float64]
OUTLIER_DEG = 15.0


@dataclass(frozen=True)
class AxisStats:
    bias_deg: float
    std_deg: float
    mean_deg: float
    max_deg: float
    outliers: int
    count: int


def joint_frame(axes: Array) -> Array:
    """3×3 orthonormal frame (columns) from the true axes (one or two rows)."""
    w1 = so3.unit(axes[0])
    if len(axes) > 1:
        w2 = axes[1] - (axes[1] @ w1) * w1
    else:
        w2 = np.cross(w1, np.eye(3)[int(np.argmin(np.abs(w1)))])
    w2 = so3.unit(w2)
    return np.stack([w1, w2, np.cross(w1, w2)], 1)


def axis_stats(estimates: Array, truths: Array, axis: int) -> AxisStats:
    """Stats of axis ``axis`` over B batches (estimates, truths: B×dof×3)."""
    local_est, local_true, errs = [], [], []
    for est, tru in zip(estimates, truths, strict=True):
        q = joint_frame(tru)
        e = so3.unit(est[axis])
        if e @ tru[axis] < 0:
            e = -e
        local_est.append(q.T @ e)
        local_true.append(q.T @ so3.unit(tru[axis]))
        errs.append(float(so3.angle_between_axes(e, tru[axis])))
    err = np.degrees(np.array(errs))
    mean_axis = so3.unit(np.mean(local_est, axis=0))
    bias = float(np.degrees(so3.angle_between_axes(mean_axis, np.mean(local_true, axis=0))))
    b = len(err)
    std = float(np.sqrt(np.sum(err**2) / max(b - 1, 1)))
    return AxisStats(bias, std, float(err.mean()), float(err.max()),
                     int(np.sum(err > OUTLIER_DEG)), b)


def errors_deg(estimates: Array, truths: Array) -> Array:
    """B×dof per-axis errors in degrees (sign-blind)."""
    return np.degrees(so3.angle_between_axes(estimates, truths))
