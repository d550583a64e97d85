"""Input and result checks shared by the estimators: one clear :class:`DataError` each."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from seaskin_gateway.core.errors import DataError

from . import so3

MIN_SAMPLES = {1: 10, 2: 30}
ROTATION_TOLERANCE = 1e-3
MIN_SPAN_DEG = 3.0
MIN_AXIS_SEPARATION_DEG = 10.0
JOINT_NAMES = {0: "axis 1 (w1, proximal)", 1: "axis 2 (w2, distal)"}


def check_dof(dof: int) -> None:
    if dof not in (1, 2):
        raise DataError(f"--dof must be 1 or 2, not {dof}")


def check_rotations(rotations: NDArray[np.float64], dof: int,
                    source: str = "input") -> NDArray[np.float64]:
    """N×3×3 proper rotations (within ROTATION_TOLERANCE), enough of them for ``dof``."""
    check_dof(dof)
    f = np.asarray(rotations, dtype=float)
    if f.ndim != 3 or f.shape[1:] != (3, 3):
        raise DataError(f"{source}: expected N×3×3 rotation matrices, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        bad = int(np.argwhere(~np.isfinite(f).all(axis=(1, 2)))[0, 0])
        raise DataError(f"{source}: sample {bad} is not finite (NaN or inf)")
    err = so3.rotation_error(f)
    if np.any(err > ROTATION_TOLERANCE):
        bad = int(np.argmax(err > ROTATION_TOLERANCE))
        det = float(np.linalg.det(f[bad]))
        raise DataError(f"{source}: sample {bad} is not a rotation matrix "
                        f"(|RᵀR − I| or |det − 1| = {err[bad]:.3g}, det = {det:.3g}; "
                        f"tolerance {ROTATION_TOLERANCE:g})")
    need = MIN_SAMPLES[dof]
    if len(f) < need:
        raise DataError(f"{source}: {len(f)} samples are too few for a {dof}-DOF fit "
                        f"(need at least {need})")
    return f


def check_motion(angles: NDArray[np.float64], axes: NDArray[np.float64],
                 min_span_deg: float = MIN_SPAN_DEG) -> None:
    """Refuse a fit whose motion cannot identify an axis: say which axis barely moved."""
    span = np.degrees(np.percentile(angles, 99, axis=0) - np.percentile(angles, 1, axis=0))
    for i, s in enumerate(span):
        if s < min_span_deg:
            hint = " (or fit it with --dof 1)" if len(span) == 2 else ""
            raise DataError(f"degenerate motion: {JOINT_NAMES[i]} barely moved — its joint "
                            f"angle spans only {s:.2f}° (need ≥ {min_span_deg:g}°); record "
                            f"motion about that axis{hint}")
    if len(axes) == 2:
        sep = float(np.degrees(so3.angle_between_axes(axes[0], axes[1])))
        if sep < MIN_AXIS_SEPARATION_DEG:
            raise DataError(f"degenerate motion: the two axes came out {sep:.1f}° apart "
                            "(nearly parallel); the data looks like 1-DOF motion — "
                            "try --dof 1")


def check_total_motion(rotations: NDArray[np.float64],
                       min_span_deg: float = MIN_SPAN_DEG) -> None:
    ang = np.degrees(np.linalg.norm(so3.log(rotations), axis=1))
    if float(ang.max()) < min_span_deg:
        raise DataError(f"degenerate motion: the joint barely moved (largest rotation "
                        f"{ang.max():.2f}°, need ≥ {min_span_deg:g}°)")
