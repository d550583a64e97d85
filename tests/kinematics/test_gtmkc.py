"""GTM-KC on small problems: its accuracy class, the BCH sign trap, inverse kinematics."""

from __future__ import annotations

import numpy as np
from seaskin_host.kinematics import simulate as sim
from seaskin_host.kinematics import so3
from seaskin_host.kinematics.gtmkc import (
    GridSpec,
    basis,
    fit_gtmkc,
    inverse_kinematics,
    mapping,
    newton_raphson,
)

SMALL = GridSpec(24)


def _errors_deg(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    return np.degrees(so3.angle_between_axes(est, true))


def test_basis_times_mapping_is_the_bch_series() -> None:
    rng = np.random.default_rng(1)
    axes = sim.random_axes(rng)
    theta = rng.uniform(-0.5, 0.5, size=(50, 2))
    for order in (1, 2, 3):
        series = so3.bch(axes[0] * theta[:, :1], axes[1] * theta[:, 1:], order)
        np.testing.assert_allclose(basis(theta, order) @ mapping(axes, order), series,
                                   atol=1e-12)


def test_two_dof_within_its_accuracy_class() -> None:
    rng = np.random.default_rng(2)
    errs = [_errors_deg(fit_gtmkc(d.rotations, grid=SMALL).axes, d.axes)
            for d in (sim.simulate(rng, n=1000) for _ in range(3))]
    e = np.array(errs)
    assert e[:, 0].max() < 6.0  # w1 (the short ±30° joint): ~1–3° at zero noise
    assert e[:, 1].max() < 1.5


def test_published_bch_sign_biases_w1() -> None:
    rng = np.random.default_rng(3)
    good, bad = [], []
    for _ in range(3):
        d = sim.simulate(rng, n=1000)
        good.append(_errors_deg(fit_gtmkc(d.rotations, grid=SMALL).axes[0], d.axes[0]))
        bad.append(_errors_deg(fit_gtmkc(d.rotations, grid=SMALL, published_sign=True)
                               .axes[0], d.axes[0]))
    assert np.mean(bad) > 2 * np.mean(good)
    assert np.mean(bad) > 5.0


def test_one_dof_case() -> None:
    d = sim.simulate(np.random.default_rng(4), dof=1, n=400, noise_max_deg=3.0)
    r = fit_gtmkc(d.rotations, 1, grid=SMALL)
    assert r.axes.shape == (1, 3)
    assert _errors_deg(r.axes[0], d.axes[0]) < 1.0


def test_newton_raphson_improves_on_the_pseudoinverse_angles() -> None:
    d = sim.simulate(np.random.default_rng(5), n=300)
    r = fit_gtmkc(d.rotations, grid=SMALL, refine_angles=False)
    f = so3.log(d.rotations)
    omega = r.axes * np.sign(np.sum(r.axes * d.axes, axis=1))[:, None]
    seed = inverse_kinematics(f, omega)
    refined = newton_raphson(d.rotations, omega, seed)
    err_seed = np.degrees(np.abs(seed - d.angles)).mean()
    err_nr = np.degrees(np.abs(refined - d.angles)).mean()
    assert err_nr < err_seed / 3
    assert err_nr < 2.0


def test_learned_prior_beats_equal_weights_on_a_grid_wider_than_the_motion() -> None:
    """The fold trap: a 2× grid at 24° noise. On this dataset (from the reproduce ablation,
    seed (2022, 27, 2, 4)) the equal-weight fit folds w1 ~90°; learned weights do not."""
    d = sim.simulate(np.random.default_rng([2022, 27, 2, 4]), n=2000, noise_max_deg=24.0)
    wide = GridSpec(30, scale=2.0)
    equal = _errors_deg(fit_gtmkc(d.rotations, grid=wide, prior="equal").axes[0], d.axes[0])
    learned = _errors_deg(fit_gtmkc(d.rotations, grid=wide).axes[0], d.axes[0])
    assert learned < 5.0
    assert equal > learned + 10.0
