"""A peer on 1-DOF hinges: qmt's ``jointAxisEstHingeOlsson`` (gyroscope + accelerometer).

Two IMUs on either side of a hinge follow smooth random trajectories; the simulator
gives each its body-frame gyroscope and accelerometer (specific force, gravity
included, lever arms to the joint centre) and the two orientations. qmt sees the IMU
signals; our 1-DOF null-vector method (and GTM-KC's 1-DOF case) sees the relative
orientation with mocap-like noise. Both report the hinge axis in each sensor's frame.
"""

from __future__ import annotations

import contextlib
import io
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import so3
from .fast import fit_fast
from .gtmkc import fit_gtmkc

Array = NDArray[np.float64]
GRAVITY = np.array([0.0, 0.0, 9.81])


@dataclass(frozen=True)
class HingeRecording:
    acc1: Array
    acc2: Array
    gyr1: Array
    gyr2: Array
    r1: Array  # N×3×3 orientation of sensor 1 (body → world)
    r2: Array
    j1: Array  # hinge axis in sensor 1's frame
    j2: Array  # hinge axis in sensor 2's frame


def _smooth(rng: np.random.Generator, t: Array, dims: int, amplitude: float) -> Array:
    """A sum of a few random sinusoids per dimension (0.1–1 Hz)."""
    out = np.zeros((len(t), dims))
    for _ in range(4):
        f = rng.uniform(0.1, 1.0, size=dims)
        ph = rng.uniform(0, 2 * np.pi, size=dims)
        out += np.sin(2 * np.pi * f * t[:, None] + ph) * amplitude / 2
    return out


def simulate_hinge(rng: np.random.Generator, *, seconds: float = 30.0, rate: float = 100.0,
                   gyro_noise: float = 0.01, acc_noise: float = 0.05) -> HingeRecording:
    """A hinge recording sampled at ``rate`` (derivatives taken at 10× the rate)."""
    fine = 10
    dt = 1.0 / (rate * fine)
    t = np.arange(int(seconds * rate * fine), dtype=float) * dt
    j1 = so3.unit(rng.normal(size=3))
    r0 = so3.exp(so3.unit(rng.normal(size=3)) * rng.uniform(0, np.pi))
    r1 = so3.exp(_smooth(rng, t, 3, 0.8))
    hinge = _smooth(rng, t, 1, np.radians(70))[:, 0]
    r2 = r1 @ so3.exp(j1 * hinge[:, None]) @ r0
    centre = _smooth(rng, t, 3, 0.15)
    lever1 = rng.uniform(-0.1, 0.1, size=3)
    lever2 = rng.uniform(-0.1, 0.1, size=3)

    def imu(r: Array, lever: Array) -> tuple[Array, Array]:
        pos = centre + r @ lever
        acc_w = np.gradient(np.gradient(pos, dt, axis=0), dt, axis=0)
        acc = np.einsum("kji,kj->ki", r, acc_w + GRAVITY)
        rel = np.swapaxes(r[:-1], 1, 2) @ r[1:]
        gyr = np.vstack([so3.log(rel) / dt, so3.log(rel[-1:]) / dt])
        return acc, gyr

    acc1, gyr1 = imu(r1, lever1)
    acc2, gyr2 = imu(r2, lever2)
    sl = slice(fine, -fine, fine)  # drop the edges where np.gradient is one-sided
    noise = rng.normal

    def pick(x: Array, s: float) -> Array:
        y = x[sl]
        return np.asarray(y + noise(scale=s, size=y.shape))

    return HingeRecording(pick(acc1, acc_noise), pick(acc2, acc_noise), pick(gyr1, gyro_noise),
                          pick(gyr2, gyro_noise), r1[sl], r2[sl], j1, r0.T @ j1)


def relative_rotations(rec: HingeRecording, rng: np.random.Generator,
                       noise_deg: float = 1.0) -> tuple[Array, Array]:
    """Noisy relative rotations in each sensor's frame: (F F₀ᵀ, F₀ᵀ F) with F = R1ᵀ R2."""
    def noisy(r: Array) -> Array:
        eps = so3.unit(rng.normal(size=(len(r), 3))) * np.radians(
            rng.uniform(0, noise_deg, size=(len(r), 1)))
        return np.asarray(r @ so3.exp(eps))

    f = np.swapaxes(noisy(rec.r1), 1, 2) @ noisy(rec.r2)
    return f @ f[0].T, f[0].T @ f


@dataclass(frozen=True)
class PeerRow:
    method: str
    inputs: str
    j1_err_deg: Array
    j2_err_deg: Array
    seconds: Array


def compare(rng: np.random.Generator, trials: int, progress: object = None) -> list[PeerRow]:
    """Hinge-axis errors and times of qmt, our null-vector fit and GTM-KC's 1-DOF case."""
    import qmt

    names = ("qmt jointAxisEstHingeOlsson", "fast (null vector)", "GTM-KC 1-DOF")
    inputs = ("gyr + acc (2 IMUs)", "relative orientation", "relative orientation")
    errs: dict[str, list[tuple[float, float, float]]] = {n: [] for n in names}
    for _ in range(trials):
        rec = simulate_hinge(rng)
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):  # qmt prints every GN step
            jh1, jh2 = qmt.jointAxisEstHingeOlsson(rec.acc1, rec.acc2, rec.gyr1, rec.gyr2)[:2]
        dt = time.perf_counter() - t0
        errs[names[0]].append((_err(jh1, rec.j1), _err(jh2, rec.j2), dt))
        prox, dist = relative_rotations(rec, rng)
        for name, fit in ((names[1], fit_fast), (names[2], fit_gtmkc)):
            a = fit(prox, 1)
            b = fit(dist, 1)
            errs[name].append((_err(a.axes[0], rec.j1), _err(b.axes[0], rec.j2),
                               a.seconds + b.seconds))
        if progress is not None:
            progress.update(1)  # type: ignore[attr-defined]
    rows = []
    for n, inp in zip(names, inputs, strict=True):
        e = np.array(errs[n])
        rows.append(PeerRow(n, inp, e[:, 0], e[:, 1], e[:, 2]))
    return rows


def _err(est: Array, true: Array) -> float:
    return float(np.degrees(so3.angle_between_axes(np.ravel(est), true)))
