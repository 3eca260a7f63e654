"""Rotation maths: quaternions, rotation vectors, rotation matrices, Euler angles.

One home for the vehicle (estimator, controllers, MAVLink fields), the simulator (truth, sensor
and mocap models) and the tests. Conventions (the same as MAVLink and autopilot.nav_state):
- quaternions are scalar-first [w, x, y, z], unit length, Hamilton product;
- a quaternion named q_ned_frd (and a matrix R_ned_frd) maps FRD body vectors into NED:
  v_ned = R_ned_frd @ v_frd;
- Euler angles are roll, pitch, yaw in radians of the aerospace ZYX sequence
  (R_ned_frd = Rz(yaw) Ry(pitch) Rx(roll));
- a rotation vector is axis * angle in radians (the exponential coordinates of a rotation).

Every function accepts a single item or a stack along leading axes (shape (..., 4), (..., 3),
(..., 3, 3)) so the estimator can treat all sigma points, and the simulator a whole flock, at once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

# Below this angle (rad) exp/log use their Taylor series: sin(x)/x loses precision near zero.
_SMALL_ANGLE_RAD = 1e-6


def wrap_pi(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap an angle (rad) into [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def quat_normalize(q: ArrayLike) -> np.ndarray:
    """Unit quaternion(s) with non-negative scalar part (q and -q are the same rotation)."""
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):
        n1 = math.sqrt(float(q @ q))
        if not (n1 > 0.0 and math.isfinite(n1)):
            raise ValueError("quaternion must be finite and non-zero")
        return q / (n1 if q[0] >= 0.0 else -n1)
    norm = np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    # A non-finite component makes the norm non-finite, so one check covers both faults.
    if not (np.all(norm > 0.0) and np.all(np.isfinite(norm))):
        raise ValueError("quaternion must be finite and non-zero")
    unit = q / norm
    return np.where(unit[..., :1] < 0.0, -unit, unit)


def _left_matrix(p: np.ndarray) -> np.ndarray:
    """L(p) with p ⊗ q = L(p) @ q, for one quaternion p."""
    w, x, y, z = p
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def _right_matrix(q: np.ndarray) -> np.ndarray:
    """R(q) with p ⊗ q = R(q) @ p, for one quaternion q."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def quat_multiply(p: ArrayLike, q: ArrayLike) -> np.ndarray:
    """Hamilton product p ⊗ q, shapes (..., 4); broadcasting like numpy."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    # One quaternion against a stack (the filter's reference against its sigma points) is a
    # single matrix product.
    if p.ndim == 1 and q.ndim > 1:
        return q @ _left_matrix(p).T
    if q.ndim == 1 and p.ndim > 1:
        return p @ _right_matrix(q).T
    if p.shape == (4,) and q.shape == (4,):
        a, b, c, d = (float(v) for v in p)
        e, f, g, h = (float(v) for v in q)
        return np.array(
            [
                a * e - b * f - c * g - d * h,
                a * f + b * e + c * h - d * g,
                a * g - b * h + c * e + d * f,
                a * h + b * g - c * f + d * e,
            ]
        )
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(np.broadcast_shapes(p.shape, q.shape))
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def quat_conjugate(q: ArrayLike) -> np.ndarray:
    """The inverse rotation of unit quaternion(s) q."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_rotvec(rotvec_rad: ArrayLike) -> np.ndarray:
    """Unit quaternion(s) of rotation vector(s) (axis * angle, rad), shape (..., 3) -> (..., 4)."""
    rv = np.asarray(rotvec_rad, dtype=float)
    if rv.shape == (3,):  # one vector: scalar maths is several times faster than numpy's
        x, y, z = float(rv[0]), float(rv[1]), float(rv[2])
        angle_1 = math.sqrt(x * x + y * y + z * z)
        k = 0.5 - angle_1 * angle_1 / 48.0 if angle_1 < 1e-4 else math.sin(0.5 * angle_1) / angle_1
        return np.array([math.cos(0.5 * angle_1), x * k, y * k, z * k])
    angle = np.sqrt(np.sum(rv * rv, axis=-1, keepdims=True))
    out = np.empty((*rv.shape[:-1], 4))
    out[..., :1] = np.cos(0.5 * angle)
    # sin(angle/2)/angle = sinc(angle / 2pi) / 2 with numpy's normalised sinc, exact at zero.
    out[..., 1:] = rv * (0.5 * np.sinc(angle / (2.0 * np.pi)))
    return out


def rotvec_from_quat(q: ArrayLike) -> np.ndarray:
    """Rotation vector(s) (rad, angle in [0, pi]) of unit quaternion(s), (..., 4) -> (..., 3)."""
    q = np.asarray(q, dtype=float)
    # q and -q are one rotation: take the representative with w >= 0 for the shortest angle.
    q = np.where(q[..., :1] < 0.0, -q, q)
    vec = q[..., 1:]
    sin_half = np.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., :1])
    small = sin_half < _SMALL_ANGLE_RAD
    safe = np.where(small, 1.0, sin_half)
    # angle / sin(half) -> 2 / w near zero (w ~ 1).
    scale = np.where(small, 2.0 / np.maximum(q[..., :1], 1e-12), angle / safe)
    return vec * scale


def quat_to_rotmat(q: ArrayLike) -> np.ndarray:
    """R_ned_frd of q_ned_frd, shape (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty((*q.shape[:-1], 3, 3))
    r[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[..., 0, 1] = 2.0 * (x * y - w * z)
    r[..., 0, 2] = 2.0 * (x * z + w * y)
    r[..., 1, 0] = 2.0 * (x * y + w * z)
    r[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[..., 1, 2] = 2.0 * (y * z - w * x)
    r[..., 2, 0] = 2.0 * (x * z - w * y)
    r[..., 2, 1] = 2.0 * (y * z + w * x)
    r[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return r


def rotmat_to_quat(r: ArrayLike) -> np.ndarray:
    """q_ned_frd of a rotation matrix R_ned_frd, shape (3, 3) -> (4,) (w >= 0).

    Shepperd's method: pick the largest of the four squared components to divide by, so the
    result stays accurate for every rotation.
    """
    r = np.asarray(r, dtype=float)
    if r.shape != (3, 3):
        raise ValueError(f"rotation matrix must have shape (3, 3), got {r.shape}")
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    candidates = (trace, r[0, 0], r[1, 1], r[2, 2])
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    return quat_normalize(np.array(q))


def quat_to_euler(q: ArrayLike) -> np.ndarray:
    """Roll, pitch, yaw (rad, ZYX) of q_ned_frd, shape (..., 4) -> (..., 3).

    Pitch is clamped to +-pi/2 where rounding would push asin's argument past 1.
    """
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):  # one attitude (the estimator's, every frame): plain floats, same values
        w, x, y, z = q.tolist()
        return np.array(
            (
                math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
                math.asin(min(max(2.0 * (w * y - z * x), -1.0), 1.0)),
                math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
            )
        )
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack((roll, pitch, yaw), axis=-1)


def quat_from_euler_floats(
    roll_rad: float, pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """q_ned_frd [w, x, y, z] of ZYX Euler angles in rad, as plain floats: for callers that
    convert every physics step (the simulator's truth), where an array would cost more than the
    maths. Unit length to rounding."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """q_ned_frd (shape (4,), w >= 0) of ZYX Euler angles in rad."""
    return quat_normalize(np.array(quat_from_euler_floats(roll_rad, pitch_rad, yaw_rad)))


def yaw_from_quat(q: ArrayLike) -> np.ndarray:
    """Yaw (rad, ZYX) of q_ned_frd, shape (..., 4) -> (...)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotate_frd_to_ned(q_ned_frd: ArrayLike, v_frd: ArrayLike) -> np.ndarray:
    """v_ned = R_ned_frd v_frd, with broadcasting over leading axes (..., 4), (..., 3)."""
    r = quat_to_rotmat(q_ned_frd)
    return np.einsum("...ij,...j->...i", r, np.asarray(v_frd, dtype=float))


def rotate_ned_to_frd(q_ned_frd: ArrayLike, v_ned: ArrayLike) -> np.ndarray:
    """v_frd = R_ned_frd^T v_ned, with broadcasting over leading axes (..., 4), (..., 3)."""
    r = quat_to_rotmat(q_ned_frd)
    return np.einsum("...ji,...j->...i", r, np.asarray(v_ned, dtype=float))


def _rotmat_homogeneous(q: np.ndarray) -> np.ndarray:
    """R_ned_frd of a unit quaternion written as a homogeneous quadratic in q (equal to
    quat_to_rotmat's matrix for |q| = 1), shape (3, 3)."""
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def body_vector_form(v_ned: ArrayLike) -> np.ndarray:
    """F, shape (16, 3), such that a fixed NED vector seen in body axes is
    R_ned_frd(q)^T v_ned = (q outer q).ravel() @ F / |q|^2 for any non-zero quaternion q, or
    for N of them at once, (N, 16) @ F: a matrix product instead of N rotation matrices (the
    simulated magnetometer sees the earth's field this way, a whole flock per call)."""
    v = np.asarray(v_ned, dtype=float)
    e = np.eye(4)
    form = np.empty((4, 4, 3))
    for k in range(4):
        for m in range(4):
            # Polarisation of the quadratic form: the symmetric coefficient of q_k q_m.
            r = (
                _rotmat_homogeneous(e[k])
                if k == m
                else 0.5
                * (
                    _rotmat_homogeneous(e[k] + e[m])
                    - _rotmat_homogeneous(e[k])
                    - _rotmat_homogeneous(e[m])
                )
            )
            form[k, m] = r.T @ v
    return form.reshape(16, 3)
