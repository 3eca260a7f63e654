"""Rotation helpers: conventions and round trips."""

from __future__ import annotations

import numpy as np
import pytest

from flightcore.rotation import (
    quat_conjugate,
    quat_from_euler,
    quat_from_euler_floats,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_euler,
    quat_to_rotmat,
    rotate_frd_to_ned,
    rotate_ned_to_frd,
    rotmat_to_quat,
    rotvec_from_quat,
    wrap_pi,
    yaw_from_quat,
)

pytestmark = pytest.mark.unit


def random_quats(n: int, seed: int) -> np.ndarray:
    return quat_normalize(np.random.default_rng(seed).normal(size=(n, 4)))


def test_conventions_r_ned_frd_maps_body_into_ned() -> None:
    # Yaw 90 deg: the nose (body x) points east.
    q = quat_from_euler(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(rotate_frd_to_ned(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)
    # Roll 90 deg right: the right wing (body y) points down.
    q = quat_from_euler(np.pi / 2, 0.0, 0.0)
    np.testing.assert_allclose(rotate_frd_to_ned(q, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0], atol=1e-12)
    # Pitch 30 deg nose up: the nose has a negative (upward) NED z.
    q = quat_from_euler(0.0, np.radians(30.0), 0.0)
    nose = rotate_frd_to_ned(q, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(nose, [np.cos(np.radians(30)), 0.0, -0.5], atol=1e-12)
    # Scalar first: identity is [1, 0, 0, 0].
    np.testing.assert_allclose(quat_from_euler(0.0, 0.0, 0.0), [1.0, 0.0, 0.0, 0.0])


def test_euler_round_trip() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        e = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        np.testing.assert_allclose(quat_to_euler(quat_from_euler(*e)), e, atol=1e-9)
        assert abs(yaw_from_quat(quat_from_euler(*e)) - e[2]) < 1e-9


def test_euler_floats_are_the_array_form() -> None:
    # The simulator's per-step form (plain floats) is the same rotation as the array form.
    rng = np.random.default_rng(3)
    for e in rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(100, 3)):
        q = np.array(quat_from_euler_floats(*e))
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(q if q[0] >= 0 else -q, quat_from_euler(*e), atol=1e-15)


def test_rotmat_round_trip_and_orthonormal() -> None:
    for q in random_quats(200, 2):
        r = quat_to_rotmat(q)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        q_back = rotmat_to_quat(r)
        np.testing.assert_allclose(q_back, q if q[0] >= 0 else -q, atol=1e-12)


def test_rotvec_round_trip_including_tiny_and_near_pi_angles() -> None:
    rng = np.random.default_rng(3)
    axes = rng.normal(size=(300, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [np.full(100, 1e-9), rng.uniform(0, np.pi - 1e-6, 100), np.full(100, 3.1)]
    )
    rv = axes * angles[:, None]
    np.testing.assert_allclose(rotvec_from_quat(quat_from_rotvec(rv)), rv, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(quat_from_rotvec(rv), axis=1), 1.0, atol=1e-14)


def test_product_matches_matrix_product_and_inverse() -> None:
    p, q = random_quats(50, 4), random_quats(50, 5)
    pq = quat_multiply(p, q)
    np.testing.assert_allclose(
        quat_to_rotmat(pq), quat_to_rotmat(p) @ quat_to_rotmat(q), atol=1e-12
    )
    ident = quat_multiply(p, quat_conjugate(p))
    np.testing.assert_allclose(ident, np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-12)
    v = np.random.default_rng(6).normal(size=(50, 3))
    np.testing.assert_allclose(rotate_ned_to_frd(p, rotate_frd_to_ned(p, v)), v, atol=1e-12)


def test_body_rate_integration_convention() -> None:
    # q ⊗ exp(omega*dt) turns the body about its own axes: a yaw rate from a 90 deg roll
    # attitude swings the nose towards NED up/down, not east.
    q = quat_from_euler(np.pi / 2, 0.0, 0.0)
    q2 = quat_multiply(q, quat_from_rotvec([0.0, 0.0, np.pi / 2]))
    nose = rotate_frd_to_ned(q2, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(nose, [0.0, 0.0, 1.0], atol=1e-12)


def test_wrap_and_bad_input() -> None:
    assert wrap_pi(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    assert wrap_pi(-np.pi) == pytest.approx(-np.pi)
    with pytest.raises(ValueError):
        quat_normalize(np.zeros(4))
    with pytest.raises(ValueError):
        quat_normalize(np.array([1.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError):
        rotmat_to_quat(np.eye(4))
