"""Reading relative rotations from .npz / .csv and writing joint angles, with clear errors.

* ``.npz`` with an array ``F`` (N×3×3 relative rotations, proximal → distal);
* ``.csv`` with a header and either ``qw,qx,qy,qz`` (the relative rotation) or
  ``p_qw,p_qx,p_qy,p_qz,d_qw,d_qx,d_qy,d_qz`` (proximal and distal orientations in one
  world frame; the relative rotation is ``R_k = P_kᵀ D_k``, and with ``zero_pose="first"``
  the first sample is taken as the joint's zero pose, ``F_k = R_k R_0ᵀ`` (eq. 2.10)).
"""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from seaskin_gateway.core.errors import DataError

from . import so3

Array = NDArray[np.float64]
ZeroPose = Literal["first", "none"]

RELATIVE = ("qw", "qx", "qy", "qz")
PROXIMAL = ("p_qw", "p_qx", "p_qy", "p_qz")
DISTAL = ("d_qw", "d_qx", "d_qy", "d_qz")


def load_rotations(path: str | Path, zero_pose: ZeroPose = "first") -> Array:
    """N×3×3 relative rotations from ``path`` (see the module doc for the formats)."""
    p = Path(path)
    if not p.is_file():
        raise DataError(f"{p}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        return _load_npz(p)
    if suffix == ".csv":
        return _load_csv(p, zero_pose)
    raise DataError(f"{p}: unknown format {suffix or '(no suffix)'!r}; use .npz (array F) "
                    "or .csv (qw,qx,qy,qz or p_q*/d_q* columns)")


def _load_npz(p: Path) -> Array:
    try:
        with np.load(p, allow_pickle=False) as data:
            if "F" not in data.files:
                raise DataError(f"{p}: no array 'F' (found: {', '.join(data.files) or 'none'});"
                                " expected F = N×3×3 relative rotations")
            f = np.asarray(data["F"], dtype=float)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise DataError(f"{p}: not a readable .npz file ({exc})") from None
    if f.ndim != 3 or f.shape[1:] != (3, 3):
        raise DataError(f"{p}: array F has shape {f.shape}, expected N×3×3")
    return f


def _read_table(p: Path) -> tuple[list[str], Array]:
    try:
        with p.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{p}: cannot read ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{p}: empty file")
    header = [c.strip() for c in rows[0]]
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise DataError(f"{p}: line {i} has {len(row)} fields, the header has {len(header)}")
        for j, cell in enumerate(row):
            try:
                values[i - 2, j] = float(cell)
            except ValueError:
                raise DataError(f"{p}: line {i}, column {header[j]!r}: {cell!r} is not a "
                                "number") from None
    return header, values


def _quaternions(p: Path, header: list[str], values: Array, names: tuple[str, ...]) -> Array:
    q = values[:, [header.index(n) for n in names]]
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(~np.isfinite(norm) | (norm < 1e-9))
    if len(bad):
        raise DataError(f"{p}: line {bad[0] + 2}: quaternion {'/'.join(names)} is zero or "
                        "not finite")
    off = np.flatnonzero(np.abs(norm - 1.0) > 0.01)
    if len(off):
        raise DataError(f"{p}: line {off[0] + 2}: quaternion {'/'.join(names)} has norm "
                        f"{norm[off[0]]:.4f}, not a unit quaternion (a rotation)")
    return so3.from_quaternions(q)


def _load_csv(p: Path, zero_pose: ZeroPose) -> Array:
    header, values = _read_table(p)
    have = set(header)
    if set(RELATIVE) <= have:
        return _quaternions(p, header, values, RELATIVE)
    if set(PROXIMAL + DISTAL) <= have:
        prox = _quaternions(p, header, values, PROXIMAL)
        dist = _quaternions(p, header, values, DISTAL)
        rel = np.swapaxes(prox, 1, 2) @ dist
        if zero_pose == "first" and len(rel):
            rel = rel @ rel[0].T
        return np.asarray(rel)
    missing_rel = [c for c in RELATIVE if c not in have]
    missing_pd = [c for c in PROXIMAL + DISTAL if c not in have]
    raise DataError(f"{p}: needs columns {','.join(RELATIVE)} (missing "
                    f"{','.join(missing_rel)}) or {','.join(PROXIMAL + DISTAL)} (missing "
                    f"{','.join(missing_pd)}); found {','.join(header)}")


def save_angles(path: str | Path, angles: Array) -> Path:
    """Joint angles (degrees) as CSV ``theta1_deg[,theta2_deg]``, one row per sample."""
    p = Path(path)
    names = [f"theta{i + 1}_deg" for i in range(angles.shape[1])]
    try:
        np.savetxt(p, np.degrees(angles), delimiter=",", header=",".join(names), comments="",
                   fmt="%.6f")
    except OSError as exc:
        raise DataError(f"{p}: cannot write ({exc})") from None
    return p


def save_npz(path: str | Path, rotations: Array, **extra: Array) -> Path:
    p = Path(path)
    np.savez(p, F=rotations, **extra)  # type: ignore[arg-type]
    return p
