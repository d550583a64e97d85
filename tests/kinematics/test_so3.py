"""SO(3) helpers and the BCH series, checked numerically against expm/logm."""

from __future__ import annotations

import numpy as np
import pytest
from seaskin_host.kinematics import so3


def _random_vectors(rng: np.random.Generator, n: int, max_angle: float) -> np.ndarray:
    axis = so3.unit(rng.normal(size=(n, 3)))
    return axis * rng.uniform(0, max_angle, size=(n, 1))


def test_exp_matches_scipy_expm_and_is_a_rotation() -> None:
    from scipy.linalg import expm

    rng = np.random.default_rng(1)
    v = _random_vectors(rng, 20, 3.0)
    r = so3.exp(v)
    for vi, ri in zip(v, r, strict=True):
        np.testing.assert_allclose(ri, expm(so3.hat(vi)), atol=1e-12)
    assert float(so3.rotation_error(r).max()) < 1e-12


@pytest.mark.parametrize("max_angle", [1e-9, 1e-4, 1.0, 3.0, np.pi - 1e-5])
def test_log_inverts_exp(max_angle: float) -> None:
    rng = np.random.default_rng(2)
    v = _random_vectors(rng, 200, max_angle)
    np.testing.assert_allclose(so3.log(so3.exp(v)), v, atol=1e-8)


def test_log_at_pi_returns_a_vector_of_length_pi() -> None:
    axis = so3.unit(np.array([0.3, -0.5, 0.8]))
    r = so3.exp(axis * np.pi)
    v = so3.log(r[None])[0]
    assert abs(np.linalg.norm(v) - np.pi) < 1e-9
    np.testing.assert_allclose(so3.exp(v), r, atol=1e-9)


def test_hat_vee_and_cross_product() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 3))
    np.testing.assert_allclose(so3.hat(a) @ b, np.cross(a, b), atol=1e-14)
    np.testing.assert_allclose(so3.vee(so3.hat(a)), a, atol=1e-14)
    # The commutator of skew matrices is the skew matrix of the cross product.
    comm = so3.hat(a) @ so3.hat(b) - so3.hat(b) @ so3.hat(a)
    np.testing.assert_allclose(comm, so3.hat(np.cross(a, b)), atol=1e-12)


def _truncation_error(a: np.ndarray, b: np.ndarray, order: int, published: bool) -> float:
    exact = so3.log(so3.exp(a[None]) @ so3.exp(b[None]))[0]
    return float(np.linalg.norm(exact - so3.bch(a, b, order, published_sign=published)))


def test_bch_third_order_sign_is_plus_and_the_published_minus_is_wrong() -> None:
    """Halving both arguments shrinks the order-k truncation error by 2^(k+1)."""
    rng = np.random.default_rng(4)
    a, b = so3.unit(rng.normal(size=(2, 3))) * 0.2
    ratios = {}
    for order, published in ((1, False), (2, False), (3, False), (3, True)):
        e1 = _truncation_error(a, b, order, published)
        e2 = _truncation_error(a / 2, b / 2, order, published)
        ratios[(order, published)] = e1 / e2
    assert 3.5 < ratios[(1, False)] < 4.5  # error ~ h²
    assert 7.0 < ratios[(2, False)] < 9.0  # error ~ h³
    assert 14.0 < ratios[(3, False)] < 18.0  # error ~ h⁴: the series is right
    assert 7.0 < ratios[(3, True)] < 9.0  # the printed sign leaves an h³ error
    assert _truncation_error(a, b, 3, False) < _truncation_error(a, b, 3, True) / 5


def test_quaternions_match_axis_angle() -> None:
    axis = so3.unit(np.array([1.0, 2.0, -0.5]))
    angle = 0.7
    q = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
    np.testing.assert_allclose(so3.from_quaternions(q[None])[0], so3.exp(axis * angle),
                               atol=1e-12)


def test_axis_angle_is_sign_blind() -> None:
    u = np.array([0.0, 0.0, 1.0])
    v = np.array([0.0, np.sin(0.1), -np.cos(0.1)])
    assert abs(float(so3.angle_between_axes(u, v)) - 0.1) < 1e-12
