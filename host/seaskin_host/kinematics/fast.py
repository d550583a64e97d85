"""The fast estimator: an invariant of the 2-DOF chain, solved algebraically then by LM.

For ``F = e^{[w1]θ1} e^{[w2]θ2}``, ``F w2 = e^{[w1]θ1} w2`` and ``w1ᵀ e^{[w1]θ1} = w1ᵀ``,
so ``w1ᵀ F_k w2 = w1ᵀ w2`` for every sample whatever the joint angles. The residual
``e_k = acos(w1ᵀ F_k w2) − acos(w1ᵀ w2)`` is an angle whose noise variance is the same
for every sample (the acos derivative is exactly the Sampson normaliser
``|(F_kᵀ w1) × w2|``).

Start: ``r_k = w1ᵀ (F_k − I) w2`` is bilinear, so ``Σ r_k² = w2ᵀ M(w1) w2`` with M read
off a 3⁴ tensor accumulated once in O(N); the Taubin normaliser ``Σ |(F_kᵀw1)×w2|²``
is ``w2ᵀ Nn(w1) w2`` from a second tensor. For each w1 on a hemisphere grid, w2 is the
smallest generalized eigenvector of (M, Nn); the best few seed Levenberg-Marquardt on
S²×S². With ``free_constant`` the constant is a parameter instead (the distal frame
has an unknown offset, w2 is then in the distal frame).

1-DOF: the axis is the null vector of ``Σ (F_k − I)ᵀ (F_k − I)``.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from . import so3
from .checks import check_motion, check_rotations, check_total_motion
from .result import AxisEstimate, canonical_signs
from .threads import one_blas_thread

Array = NDArray[np.float64]

GRID_POINTS = 400
SEEDS = 3
SEED_COST_RATIO = 3.0  # LM is also started from other local minima at most this much worse
MAX_LM_ITER = 30


def fibonacci_hemisphere(n: int) -> Array:
    """``n`` nearly uniform unit vectors with z ≥ 0 (axes are sign-blind)."""
    i = np.arange(n) + 0.5
    z = 1.0 - i / n
    r = np.sqrt(1.0 - z * z)
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def angle_about(axis: Array, frm: Array, to: Array) -> Array:
    """Signed angle (rad) of the rotation about ``axis`` taking ``frm`` to ``to`` (N×3)."""
    p = frm - (frm @ axis)[..., None] * axis
    q = to - (to @ axis)[..., None] * axis
    return np.arctan2(np.cross(p, q) @ axis, np.sum(p * q, axis=-1))


def joint_angles_2dof(rotations: Array, w1: Array, w2: Array) -> Array:
    """Closed-form (θ1, θ2) per sample: ``F w2 = e^{w1θ1} w2``, ``e^{w2θ2} Fᵀ w1 = w1``."""
    fw2 = rotations @ w2
    ftw1 = w1 @ rotations
    t1 = angle_about(w1, np.broadcast_to(w2, fw2.shape), fw2)
    t2 = angle_about(w2, ftw1, np.broadcast_to(w1, ftw1.shape))
    return np.stack([t1, t2], 1)


def joint_angles_1dof(rotations: Array, w: Array) -> Array:
    s = so3.vee(rotations) @ w
    c = (np.trace(rotations, axis1=1, axis2=2) - 1.0) / 2.0
    return np.arctan2(s, c)[:, None]


def fit_1dof(rotations: Array) -> tuple[Array, float]:
    """Null vector of ``Σ (F_k − I)ᵀ(F_k − I)`` and the mean residual per sample."""
    g = rotations - np.eye(3)
    m = np.einsum("kai,kaj->ij", g, g)
    val, vec = np.linalg.eigh(m)
    return vec[:, 0], float(val[0] / len(rotations))


def _tangent(w: Array) -> Array:
    a = np.eye(3)[int(np.argmin(np.abs(w)))]
    b1 = so3.unit(np.cross(w, a))
    return np.stack([b1, np.cross(w, b1)], 1)


def algebraic_candidates(rotations: Array, free_constant: bool, grid: int = GRID_POINTS,
                         seeds: int = SEEDS) -> list[tuple[Array, Array]]:
    """The ``seeds`` best (w1, w2) from the normalised algebraic cost over a w1 grid."""
    n = len(rotations)
    g = rotations - (rotations.mean(0) if free_constant else np.eye(3))
    t = np.einsum("kai,kbj->aibj", g, g).reshape(9, 9)
    s = np.einsum("kai,kbj->aibj", rotations, rotations).reshape(9, 9)
    cand = fibonacci_hemisphere(grid)
    ww = np.einsum("ca,cb->cab", cand, cand).reshape(len(cand), 9)
    # M(w1)_ij = Σ_ab w1_a w1_b T[a,i,b,j]: contract the (a, b) index pairs.
    m = np.einsum("cp,pq->cq", ww, _pairs(t)).reshape(-1, 3, 3)
    nn = n * np.eye(3) - np.einsum("cp,pq->cq", ww, _pairs(s)).reshape(-1, 3, 3)
    nn = nn + 1e-9 * n * np.eye(3)
    lc = np.linalg.cholesky(nn)
    li = np.linalg.inv(lc)
    c = li @ m @ np.swapaxes(li, 1, 2)
    val, vec = np.linalg.eigh((c + np.swapaxes(c, 1, 2)) / 2)
    w2 = so3.unit(np.einsum("cji,cj->ci", li, vec[:, :, 0]))
    order = np.argsort(val[:, 0])
    best = max(float(val[order[0], 0]), 1e-300)
    picked: list[tuple[Array, Array]] = []
    for i in order:
        if val[i, 0] > SEED_COST_RATIO * best:
            break
        if all(so3.angle_between_axes(cand[i], p[0]) > np.radians(15) for p in picked):
            picked.append((cand[i], w2[i]))
        if len(picked) == seeds:
            break
    return picked


def _pairs(t: Array) -> Array:
    """Reorder a (a,i)(b,j) 9×9 tensor to (a,b)(i,j) so (w1⊗w1) contracts with it."""
    return t.reshape(3, 3, 3, 3).transpose(0, 2, 1, 3).reshape(9, 9)


def _products(flat: Array, w1: Array, w2: Array) -> tuple[Array, Array]:
    """``F_k w2`` and ``F_kᵀ w1`` (N×3 each) from N×9 row-major rotations, one GEMM."""
    eye = np.eye(3)
    both = flat @ np.hstack([np.kron(eye, w2).T, np.kron(w1, eye).T])
    return both[:, :3], both[:, 3:]


def _residuals(flat: Array, w1: Array, w2: Array, gamma: float | None
               ) -> tuple[Array, Array, Array, Array, Array]:
    fw2, ftw1 = _products(flat, w1, w2)
    r = np.clip(fw2 @ w1, -1 + 1e-12, 1 - 1e-12)
    sk = np.sqrt(1.0 - r * r)
    if gamma is None:
        c = float(np.clip(w1 @ w2, -1 + 1e-12, 1 - 1e-12))
        e = np.arccos(r) - np.arccos(c)
    else:
        e = np.arccos(r) - gamma
    return e, r, sk, fw2, ftw1


def levenberg_marquardt(rotations: Array, w1: Array, w2: Array, free_constant: bool,
                        max_iter: int = MAX_LM_ITER) -> tuple[Array, Array, float, int]:
    """Minimise Σ e_k² over (w1, w2) ∈ S²×S² (and the constant if free)."""
    flat = np.ascontiguousarray(rotations).reshape(-1, 9)
    gamma = (float(np.median(np.arccos(np.clip(flat @ np.kron(w1, w2), -1, 1))))
             if free_constant else None)
    e, _, sk, fw2, ftw1 = _residuals(flat, w1, w2, gamma)
    cost = float(e @ e)
    lam = 1e-4
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 — the count is reported
        b1, b2 = _tangent(w1), _tangent(w2)
        d1 = -(fw2 / sk[:, None])
        d2 = -(ftw1 / sk[:, None])
        if gamma is None:
            sc = np.sqrt(max(1.0 - float(w1 @ w2) ** 2, 1e-24))
            d1 = d1 + w2 / sc
            d2 = d2 + w1 / sc
            jac = np.hstack([d1 @ b1, d2 @ b2])
        else:
            jac = np.hstack([d1 @ b1, d2 @ b2, -np.ones((len(e), 1))])
        h = jac.T @ jac
        grad = jac.T @ e
        improved = False
        for _ in range(10):
            step = -np.linalg.solve(h + lam * np.diag(np.diag(h) + 1e-12), grad)
            n1 = so3.unit(w1 + b1 @ step[:2])
            n2 = so3.unit(w2 + b2 @ step[2:4])
            ng = None if gamma is None else gamma + float(step[4])
            ne, _, nsk, nfw2, nftw1 = _residuals(flat, n1, n2, ng)
            ncost = float(ne @ ne)
            if ncost < cost:
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
        done = cost - ncost < 1e-10 * max(cost, 1e-30) or float(np.abs(step).max()) < 1e-10
        w1, w2, gamma, e, sk, fw2, ftw1, cost = n1, n2, ng, ne, nsk, nfw2, nftw1, ncost
        lam = max(lam / 10.0, 1e-12)
        if done:
            break
    return w1, w2, cost, it


@one_blas_thread
def fit_fast(rotations: Array, dof: int = 2, *, free_constant: bool = False,
             check: bool = True) -> AxisEstimate:
    """Estimate the joint axes of N×3×3 relative rotations (proximal → distal)."""
    t0 = time.perf_counter()
    f = check_rotations(rotations, dof) if check else np.asarray(rotations, dtype=float)
    if check:
        check_total_motion(f)
    if dof == 1:
        w, cost = fit_1dof(f)
        angles = joint_angles_1dof(f, w)
        axes = w[None, :]
        iters = 1
    else:
        best: tuple[Array, Array, float, int] | None = None
        iters = 0
        for w1, w2 in algebraic_candidates(f, free_constant):
            res = levenberg_marquardt(f, w1, w2, free_constant)
            iters += res[3]
            if best is None or res[2] < best[2]:
                best = res
        assert best is not None
        w1, w2, cost, _ = best
        cost /= len(f)
        angles = joint_angles_2dof(f, w1, w2)
        axes = np.stack([w1, w2])
    axes, angles = canonical_signs(axes, angles)
    if check:
        check_motion(angles, axes)
    seconds = time.perf_counter() - t0
    rms = float(np.degrees(np.sqrt(max(cost, 0.0))))
    return AxisEstimate(axes, angles, "fast", iters, seconds, cost,
                        {"rms_residual_deg": rms})
