"""One recording in, one axis estimate out: what ``seaskin-host kinematics estimate`` runs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from seaskin_gateway.core.errors import DataError

from .checks import check_rotations
from .fast import fit_fast
from .gtmkc import DEFAULT_PRIOR, GridSpec, fit_gtmkc
from .io import ZeroPose, load_rotations, save_angles
from .result import AxisEstimate


@dataclass(frozen=True)
class EstimateReport:
    input: Path
    result: AxisEstimate
    angles_file: Path | None

    def to_json(self) -> dict[str, object]:
        out = self.result.to_json()
        out["input"] = str(self.input)
        out["angles_file"] = None if self.angles_file is None else str(self.angles_file)
        return out

    def summary(self) -> str:
        r = self.result
        lines = [f"{self.input}: {len(r.angles)} samples, {r.dof}-DOF, method {r.method}"]
        for i, a in enumerate(r.axes):
            lines.append(f"  w{i + 1} = [{a[0]:+.5f}, {a[1]:+.5f}, {a[2]:+.5f}]   "
                         f"θ{i + 1} spans {np.degrees(np.ptp(r.angles[:, i])):.1f}°")
        if r.dof == 2:
            sep = np.degrees(np.arccos(np.clip(r.axes[0] @ r.axes[1], -1, 1)))
            lines.append(f"  angle between the axes: {sep:.2f}°")
        extra = ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                          for k, v in r.details.items())
        lines.append(f"  {r.iterations} iterations, {r.seconds * 1000:.1f} ms"
                     + (f"; {extra}" if extra else ""))
        if self.angles_file is not None:
            lines.append(f"  joint angles written to {self.angles_file}")
        return "\n".join(lines)


def estimate_file(path: str | Path, *, dof: int, method: str = "fast",
                  zero_pose: ZeroPose = "first", free_constant: bool = False, order: int = 3,
                  prior: str | None = None, grid: int = 30,
                  angles_path: str | Path | None = None) -> EstimateReport:
    p = Path(path)
    rotations = check_rotations(load_rotations(p, zero_pose), dof, source=str(p))
    if method == "fast":
        result = fit_fast(rotations, dof, free_constant=free_constant)
    elif method == "gtm-kc":
        if free_constant:
            raise DataError("--free-constant applies to the fast method only")
        result = fit_gtmkc(rotations, dof, order=order, grid=GridSpec(grid),
                           prior=prior or DEFAULT_PRIOR)  # type: ignore[arg-type]
    else:
        raise DataError(f"unknown method {method!r} (fast or gtm-kc)")
    written = None if angles_path is None else save_angles(angles_path, result.angles)
    return EstimateReport(p, result, written)
