"""SO(3) and so(3) helpers, vectorised over a leading batch axis.

Vectors ``v`` (…×3) stand for skew matrices ``[v]`` (eq. 2.4); ``exp``/``log`` are
Rodrigues' formula and its inverse, valid up to and including rotations by π.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

_EPS = 1e-12


def hat(v: ArrayLike) -> Array:
    """Skew-symmetric matrices ``[v]`` with ``[v] x = v × x`` (…×3 → …×3×3)."""
    a = np.asarray(v, dtype=float)
    z = np.zeros(a.shape[:-1])
    x, y, w = a[..., 0], a[..., 1], a[..., 2]
    return np.stack([np.stack([z, -w, y], -1),
                     np.stack([w, z, -x], -1),
                     np.stack([-y, x, z], -1)], -2)


def vee(m: ArrayLike) -> Array:
    """Inverse of :func:`hat` (uses the skew part of ``m``)."""
    a = np.asarray(m, dtype=float)
    return 0.5 * np.stack([a[..., 2, 1] - a[..., 1, 2],
                           a[..., 0, 2] - a[..., 2, 0],
                           a[..., 1, 0] - a[..., 0, 1]], -1)


def exp(v: ArrayLike) -> Array:
    """Rotation matrices ``e^[v]`` (…×3 → …×3×3)."""
    a = np.asarray(v, dtype=float)
    th = np.linalg.norm(a, axis=-1)[..., None, None]
    k = hat(a)
    small = th < 1e-6
    th_safe = np.where(small, 1.0, th)
    s = np.where(small, 1.0 - th**2 / 6.0, np.sin(th_safe) / th_safe)
    c = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(th_safe)) / th_safe**2)
    return np.eye(3) + s * k + c * (k @ k)


def log(r: ArrayLike) -> Array:
    """Rotation vectors ``v`` with ``e^[v] = R`` and ``|v| ≤ π`` (…×3×3 → …×3)."""
    m = np.asarray(r, dtype=float)
    cos = np.clip((np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(cos)
    w = vee(m)  # = sin(θ) · axis
    sin = np.sin(th)
    small = th < 1e-6
    scale = np.where(small, 1.0 + th**2 / 6.0, th / np.where(small, 1.0, sin))
    out = w * scale[..., None]
    near_pi = th > np.pi - 1e-3
    if np.any(near_pi):
        # sin θ → 0: take the axis from the symmetric part, R + I = 2 a aᵀ (at θ = π).
        mp = m[near_pi]
        sym = (mp + np.swapaxes(mp, -1, -2)) / 2.0 - cos[near_pi][:, None, None] * np.eye(3)
        idx = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        col = np.take_along_axis(sym, idx[:, None, None].repeat(3, 1), axis=-1)[..., 0]
        axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
        sign = np.sign(np.einsum("ij,ij->i", axis, w[near_pi]))
        sign[sign == 0] = 1.0
        out[near_pi] = axis * (sign * th[near_pi])[:, None]
    return out


def bch(a: ArrayLike, b: ArrayLike, order: int = 3, published_sign: bool = False) -> Array:
    """Baker-Campbell-Hausdorff series of ``log(e^[a] e^[b])`` truncated at ``order`` (1–3).

    ``a + b + ½ a×b + (1/12)(a×(a×b) + b×(b×a))``; the commutator of skew matrices is
    the cross product of their vectors. ``published_sign`` reproduces eq. 2.13's minus
    sign on the last term (wrong: the error is then third order, not fourth).
    """
    if order not in (1, 2, 3):
        raise ValueError(f"BCH order must be 1, 2 or 3, not {order}")
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    out = x + y
    if order >= 2:
        out = out + 0.5 * np.cross(x, y)
    if order >= 3:
        last = np.cross(y, np.cross(y, x))
        out = out + (np.cross(x, np.cross(x, y)) + (-last if published_sign else last)) / 12.0
    return out


def angle_between_axes(u: ArrayLike, v: ArrayLike) -> Array:
    """Angle (rad) between two axis lines, sign-blind (an axis and its negative agree)."""
    a = np.asarray(u, dtype=float)
    b = np.asarray(v, dtype=float)
    c = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.arccos(np.clip(c, 0.0, 1.0))


def rotation_error(r: ArrayLike) -> Array:
    """How far each matrix is from SO(3): max(|RᵀR − I|, |det R − 1|)."""
    m = np.asarray(r, dtype=float)
    ortho = np.abs(np.swapaxes(m, -1, -2) @ m - np.eye(3)).max(axis=(-2, -1))
    return np.maximum(ortho, np.abs(np.linalg.det(m) - 1.0))


def from_quaternions(q: ArrayLike) -> Array:
    """Rotation matrices from (…×4) quaternions ``w, x, y, z`` (normalised here)."""
    a = np.asarray(q, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    w, x, y, z = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def unit(v: ArrayLike) -> Array:
    a = np.asarray(v, dtype=float)
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), _EPS)
