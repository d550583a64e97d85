"""GTM-KC (§2.3.4–2.3.5): a generative topographic mapping whose mapping is kinematics.

Observations ``f_k = log(F_k)`` are modelled as a mixture of isotropic Gaussians
centred on the images ``Φ(θ_g) W(ω)`` of a latent grid ``θ_g`` in (θ1, θ2), with the
BCH series of eq. 2.15–2.16 as the mapping:

    Φ = [θ1, θ2, ½θ1θ2, (1/12)θ1²θ2, (1/12)θ1θ2²]
    W = [ω1; ω2; ω1×ω2; ω1×(ω1×ω2); ω2×(ω2×ω1)]

(the dissertation prints −1/12 on the last column; that sign is wrong, see
:func:`so3.bch`, and ``published_sign=True`` keeps it for comparison). ω1, ω2 are not
forced to unit length, so the grid's scale is learned with them; the axes are their
directions. The EM's M-step minimises the expected squared error over (ω1, ω2) by
Gauss-Newton on ``Lᵀ W(ω) − L⁻¹ A`` (B = ΦᵀGΦ = LLᵀ, A = ΦᵀRf: 15 residuals, 6 unknowns).

Two priors on the grid points: ``"equal"`` (the published GTM) and ``"learned"`` (the
default: each point's weight re-estimated every M-step). With equal weights a grid wider
than the motion lets the fit fold w1 (up to 90°) at high noise; learned weights do not
(docs/kinematics.md, "grid prior").

Initialisation is PCA of the observations (the plane through the origin of the first
two principal directions); which component is w1 is decided by a short EM run of both
orders, keeping the likelier. Inverse kinematics: eq. 2.17 (pseudoinverse of W), then
Newton-Raphson (Gauss-Newton on the so(3) residual) seeded by it (§2.4.5).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from seaskin_gateway.core.errors import DataError

from . import so3
from .checks import check_motion, check_rotations, check_total_motion
from .result import AxisEstimate, canonical_signs
from .threads import one_blas_thread

Array = NDArray[np.float64]
Prior = Literal["learned", "equal"]
DEFAULT_PRIOR: Prior = "learned"
_FLOOR = np.float32(-60.0)  # log-responsibility floor: e^-60 ≈ 1e-26 is still normal


@dataclass(frozen=True)
class GridSpec:
    """The latent grid: ``points`` per joint over the data's extent (PCA projections)
    widened by ``scale`` about its centre, or over explicit ``ranges`` (radians)."""

    points: int = 30
    scale: float = 1.0
    ranges: tuple[tuple[float, float], ...] | None = None


def basis(theta: Array, order: int = 3, published_sign: bool = False) -> Array:
    """Φ(θ) of eq. 2.15 (K×dof → K×P); 1-DOF is just θ."""
    if theta.shape[1] == 1:
        return theta.copy()
    t1, t2 = theta[:, 0], theta[:, 1]
    cols = [t1, t2]
    if order >= 2:
        cols.append(0.5 * t1 * t2)
    if order >= 3:
        cols.append(t1 * t1 * t2 / 12.0)
        cols.append((-1.0 if published_sign else 1.0) * t1 * t2 * t2 / 12.0)
    return np.stack(cols, 1)


def mapping(omega: Array, order: int = 3) -> Array:
    """W(ω) of eq. 2.16 (dof×3 → P×3)."""
    if omega.shape[0] == 1:
        return omega.copy()
    w1, w2 = omega
    rows = [w1, w2]
    if order >= 2:
        w12 = _cross(w1, w2)
        rows.append(w12)
    if order >= 3:
        rows.append(_cross(w1, w12))
        rows.append(_cross(w2, -w12))
    return np.array(rows)


def _cross(a: Array, b: Array) -> Array:
    """Cross product of two 3-vectors (np.cross is slow for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def latent_grid(proj: Array, spec: GridSpec) -> Array:
    """K×dof grid points from the data's projections (or the spec's explicit ranges)."""
    axes_1d = []
    for i in range(proj.shape[1]):
        if spec.ranges is not None:
            lo, hi = spec.ranges[i]
        else:
            lo, hi = float(np.min(proj[:, i])), float(np.max(proj[:, i]))
            mid, half = (lo + hi) / 2, (hi - lo) / 2 * spec.scale
            lo, hi = mid - half, mid + half
        axes_1d.append(np.linspace(lo, hi, spec.points))
    mesh = np.meshgrid(*axes_1d, indexing="ij")
    return np.stack([m.ravel() for m in mesh], 1)


def _solve_omega(omega: Array, a: Array, b: Array, order: int, steps: int = 6) -> Array:
    """argmin tr(WᵀBW) − 2 tr(WᵀA) over ω, by Gauss-Newton from the current ω."""
    p = b.shape[0]
    lc = np.linalg.cholesky(b + 1e-12 * np.trace(b) / p * np.eye(p))
    target = np.linalg.solve(lc, a)

    def res(x: Array) -> Array:
        return (lc.T @ mapping(x.reshape(-1, 3), order) - target).ravel()

    x = omega.ravel().copy()
    r = res(x)
    cost = float(r @ r)
    for _ in range(steps):
        h = 1e-7 * max(1.0, float(np.abs(x).max()))
        jac = np.stack([(res(x + h * e) - r) / h for e in np.eye(len(x))], 1)
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        for _ in range(8):
            nr = res(x + step)
            if float(nr @ nr) <= cost:
                break
            step = step / 2
        else:
            break
        x = x + step
        ncost = float(nr @ nr)
        r = nr
        if cost - ncost <= 1e-12 * max(cost, 1e-30):
            cost = ncost
            break
        cost = ncost
    return x.reshape(omega.shape)


@dataclass
class _State:
    omega: Array
    beta: float
    prior: Array
    loglik: float = -np.inf
    iterations: int = 0


def _em(f: Array, grid: Array, state: _State, *, order: int, prior: Prior,
        published_sign: bool, max_iter: int, tol: float) -> _State:
    """EM iterations until the axes move less than ``tol`` rad (or ``max_iter``).

    The K×N work is done in float32 with the per-sample |f|² term dropped from the
    exponent (it cancels in the responsibilities and is added back to the likelihood).
    """
    phi = basis(grid, order, published_sign)
    f2 = np.sum(f * f, axis=1)
    f32t = np.ascontiguousarray(f.T, dtype=np.float32)
    n, d = f.shape
    y = phi @ mapping(state.omega, order)
    for _ in range(max_iter):
        c = (np.log(state.prior + 1e-300) - 0.5 * state.beta * np.sum(y * y, 1))
        logp = y.astype(np.float32) @ f32t
        logp *= np.float32(state.beta)
        logp += c.astype(np.float32)[:, None]
        top = logp.max(0)
        logp -= top
        np.maximum(logp, _FLOOR, out=logp)  # keep exp() out of the (slow) subnormals
        np.exp(logp, out=logp)
        tot = np.ones(len(logp), dtype=np.float32) @ logp
        logp /= tot
        tot = tot.astype(np.float64)
        loglik = float(np.sum(top + np.log(tot)) - 0.5 * state.beta * f2.sum()
                       + 0.5 * n * d * np.log(state.beta / (2 * np.pi)))
        g = (logp @ np.ones(n, dtype=np.float32)).astype(np.float64)
        rf = (logp @ f.astype(np.float32)).astype(np.float64)
        a = phi.T @ rf
        b = phi.T @ (g[:, None] * phi)
        old = so3.unit(state.omega)
        state.omega = _solve_omega(state.omega, a, b, order)
        y = phi @ mapping(state.omega, order)
        sq = float(f2.sum() - 2.0 * np.sum(y * rf) + np.sum(g * np.sum(y * y, 1)))
        state.beta = n * d / max(sq, 1e-30)
        if prior == "learned":
            state.prior = g / n
        state.iterations += 1
        moved = float(np.max(so3.angle_between_axes(old, so3.unit(state.omega))))
        state.loglik = loglik
        if moved < tol:
            break
    return state


def pca_directions(f: Array, dof: int) -> Array:
    """The first ``dof`` principal directions of the observations (about the origin)."""
    _, vec = np.linalg.eigh(f.T @ f)
    return vec[:, ::-1][:, :dof].T.copy()


def _start(f: Array, dirs: Array, spec: GridSpec) -> tuple[Array, _State]:
    proj = f @ dirs.T
    if spec.ranges is not None:  # an explicit grid: point each direction at its range
        for i, (lo, hi) in enumerate(spec.ranges):
            if np.sign(np.mean(proj[:, i])) != np.sign(lo + hi) and lo + hi != 0:
                dirs[i] = -dirs[i]
                proj[:, i] = -proj[:, i]
    grid = latent_grid(proj, spec)
    resid = f - proj @ dirs
    var = max(float(np.mean(np.sum(resid**2, 1))), 1e-8) / f.shape[1]
    step = float(np.max(np.ptp(grid, 0))) / max(spec.points - 1, 1)
    beta = 1.0 / max(var, step**2 / 4)
    return grid, _State(dirs.copy(), beta, np.full(len(grid), 1.0 / len(grid)))


def inverse_kinematics(f: Array, omega: Array, order: int = 3,
                       published_sign: bool = False) -> Array:
    """Eq. 2.17: θ ≈ first dof columns of f W⁺, converted from grid units to radians."""
    w = mapping(omega, order)
    if published_sign and order >= 3:
        w = w.copy()
        w[4] = -w[4]
    phi = f @ np.linalg.pinv(w)
    return phi[:, :omega.shape[0]] * np.linalg.norm(omega, axis=1)


def newton_raphson(rotations: Array, axes: Array, theta: Array, iterations: int = 10
                   ) -> Array:
    """Gauss-Newton on log((e^{w1θ1} e^{w2θ2})ᵀ F) = 0 per sample, from ``theta``."""
    from .simulate import compose

    t = theta.copy()
    h = 1e-6
    for _ in range(iterations):
        r = so3.log(np.swapaxes(compose(axes, t), 1, 2) @ rotations)
        cols = []
        for i in range(t.shape[1]):
            tp = t.copy()
            tp[:, i] += h
            cols.append((so3.log(np.swapaxes(compose(axes, tp), 1, 2) @ rotations) - r) / h)
        jac = np.stack(cols, 2)  # N×3×dof
        jtj = np.swapaxes(jac, 1, 2) @ jac + 1e-12 * np.eye(t.shape[1])
        step = np.linalg.solve(jtj, -(np.swapaxes(jac, 1, 2) @ r[:, :, None]))[:, :, 0]
        t = t + step
        if float(np.abs(step).max()) < 1e-10:
            break
    return t


@one_blas_thread
def fit_gtmkc(rotations: Array, dof: int = 2, *, order: int = 3, prior: Prior = DEFAULT_PRIOR,
              grid: GridSpec | None = None, published_sign: bool = False,
              max_iter: int = 150, tol: float = 3e-4, trial_iter: int = 10,
              refine_angles: bool = True, check: bool = True) -> AxisEstimate:
    """Estimate the joint axes of N×3×3 relative rotations by GTM-KC."""
    t0 = time.perf_counter()
    if order not in (1, 2, 3):
        raise DataError(f"BCH order must be 1, 2 or 3, not {order}")
    if prior not in ("learned", "equal"):
        raise DataError(f"prior must be 'learned' or 'equal', not {prior!r}")
    spec = grid or GridSpec()
    if spec.points < 2 or (spec.ranges is not None and len(spec.ranges) != dof):
        raise DataError(f"the latent grid needs ≥ 2 points and {dof} range(s)")
    f_rot = check_rotations(rotations, dof) if check else np.asarray(rotations, dtype=float)
    if check:
        check_total_motion(f_rot)
        # The invariant fit names a joint that barely moved more reliably than the EM
        # (which can fit a folded manifold to it); it costs ~1% of a GTM-KC fit.
        from .fast import fit_fast

        fit_fast(f_rot, dof)
    f = so3.log(f_rot)
    dirs = pca_directions(f, dof)
    orders = [dirs] if dof == 1 else [dirs, dirs[::-1].copy()]
    kw = {"order": order, "prior": prior, "published_sign": published_sign, "tol": tol}
    trials = []
    for d in orders:
        g, st = _start(f, d.copy(), spec)
        trials.append((g, _em(f, g, st, max_iter=trial_iter, **kw)))  # type: ignore[arg-type]
    g, st = max(trials, key=lambda gs: gs[1].loglik)
    st = _em(f, g, st, max_iter=max(max_iter - trial_iter, 0), **kw)  # type: ignore[arg-type]
    omega = st.omega
    axes = so3.unit(omega)
    angles = inverse_kinematics(f, omega, order, published_sign)
    if refine_angles and dof == 2:
        angles = newton_raphson(f_rot, axes, angles)
    axes, angles = canonical_signs(axes, angles)
    if check:
        check_motion(angles, axes)
    seconds = time.perf_counter() - t0
    return AxisEstimate(axes, angles, "gtm-kc", st.iterations, seconds, -st.loglik / len(f),
                        {"order": order, "prior": prior, "grid_points": spec.points,
                         "grid_scale": spec.scale, "noise_deg": float(
                             np.degrees(1.0 / np.sqrt(st.beta)))})
