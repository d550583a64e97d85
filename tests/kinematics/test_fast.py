"""The fast estimator: exact at zero noise, closed-form angles, 1-DOF null vector."""

from __future__ import annotations

import numpy as np
import pytest
from seaskin_host.kinematics import simulate as sim
from seaskin_host.kinematics import so3
from seaskin_host.kinematics.fast import fit_fast, joint_angles_2dof


def _errors_deg(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    return np.degrees(so3.angle_between_axes(est, true))


@pytest.mark.parametrize(("seed", "separation"), [(1, None), (2, None), (3, 65.0),
                                                   (4, 115.0)])
def test_exact_at_zero_noise(seed: int, separation: float | None) -> None:
    d = sim.simulate(np.random.default_rng(seed), n=1500, separation_deg=separation)
    r = fit_fast(d.rotations)
    assert _errors_deg(r.axes, d.axes).max() < 1e-5
    assert r.axes[1] @ d.axes[1] > 0  # signed so that the mean θ2 (here 0°–135°) is ≥ 0
    assert np.mean(r.angles, axis=0).min() >= 0
    # Joint angles in closed form, with the sign convention of the estimated axes.
    signs = np.sign(np.sum(r.axes * d.axes, axis=1))
    np.testing.assert_allclose(r.angles * signs, d.angles, atol=1e-6)


def test_joint_angles_round_trip_forward_kinematics() -> None:
    rng = np.random.default_rng(5)
    axes = sim.random_axes(rng, 80.0)
    angles = np.radians(np.column_stack([rng.uniform(-40, 40, 300), rng.uniform(-20, 150, 300)]))
    f = sim.compose(axes, angles)
    np.testing.assert_allclose(joint_angles_2dof(f, axes[0], axes[1]), angles, atol=1e-9)


def test_noise_degrades_gracefully() -> None:
    rng = np.random.default_rng(6)
    errs = [_errors_deg(fit_fast(d.rotations).axes, d.axes)
            for d in (sim.simulate(rng, n=2000, noise_max_deg=6.0) for _ in range(5))]
    assert np.max(errs) < 5.0
    assert np.max(errs) > 0.0  # noise does move the estimate: the data are not exact


def test_one_dof_null_vector() -> None:
    d = sim.simulate(np.random.default_rng(7), dof=1, n=500)
    r = fit_fast(d.rotations, 1)
    assert r.axes.shape == (1, 3)
    assert _errors_deg(r.axes[0], d.axes[0]) < 1e-6
    np.testing.assert_allclose(np.abs(r.angles[:, 0]), np.abs(d.angles[:, 0]), atol=1e-7)


def test_free_constant_handles_a_distal_frame_offset() -> None:
    rng = np.random.default_rng(8)
    d = sim.simulate(rng, n=1500)
    offset = so3.exp(np.array([0.4, -0.9, 0.3]))
    r = fit_fast(d.rotations @ offset, free_constant=True)
    assert _errors_deg(r.axes[0], d.axes[0]) < 1e-4
    # w2 comes out in the distal frame: the true w2 rotated by the offset's inverse.
    assert _errors_deg(r.axes[1], offset.T @ d.axes[1]) < 1e-4
    tied = fit_fast(d.rotations @ offset, check=False)
    assert _errors_deg(tied.axes[0], d.axes[0]) > 1.0  # without it the offset biases w1
