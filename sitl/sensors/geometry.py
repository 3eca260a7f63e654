"""Quaternion helpers shared by the sensor and mocap models (scalar-first [w, x, y, z])."""

from __future__ import annotations

import numpy as np


def quat_to_rotation(q_ned_frd: np.ndarray) -> np.ndarray:
    """R_ned_frd, shape (3, 3), from a quaternion mapping FRD into NED (normalised here, so a
    slightly denormalised truth quaternion does not scale the vectors it rotates)."""
    q = np.asarray(q_ned_frd, dtype=float)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"q_ned_frd must be a finite non-zero quaternion of shape (4,), got {q!r}")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_rotation_batch(q_ned_frd: np.ndarray) -> np.ndarray:
    """R_ned_frd for N quaternions at once: q_ned_frd shape (N, 4) [w, x, y, z], normalised
    here; returns shape (N, 3, 3). The caller guarantees finite non-zero quaternions."""
    q = q_ned_frd / np.sqrt(np.einsum("ij,ij->i", q_ned_frd, q_ned_frd))[:, None]
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((q.shape[0], 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def _rotation_homogeneous(q: np.ndarray) -> np.ndarray:
    """R_ned_frd of a unit quaternion written as a homogeneous quadratic in q (equal to
    quat_to_rotation's matrix for |q| = 1), shape (3, 3)."""
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def body_vector_form(v_ned: np.ndarray) -> np.ndarray:
    """F, shape (16, 3), such that a fixed NED vector seen in body axes is
    R_ned_frd(q)^T v_ned = (q outer q).ravel() @ F / |q|^2 for any non-zero quaternion q, or
    for N of them at once, (N, 16) @ F: a matrix product instead of N rotation matrices (the
    magnetometer sees the earth's field this way, a whole flock per call)."""
    v = np.asarray(v_ned, dtype=float)
    e = np.eye(4)
    form = np.empty((4, 4, 3))
    for k in range(4):
        for m in range(4):
            # Polarisation of the quadratic form: the symmetric coefficient of q_k q_m.
            r = (
                _rotation_homogeneous(e[k])
                if k == m
                else 0.5
                * (
                    _rotation_homogeneous(e[k] + e[m])
                    - _rotation_homogeneous(e[k])
                    - _rotation_homogeneous(e[m])
                )
            )
            form[k, m] = r.T @ v
    return form.reshape(16, 3)


def _hamilton_tensor() -> np.ndarray:
    """C with (a*b)_j = sum_ik a_i C_ijk b_k for scalar-first quaternions."""
    c = np.zeros((4, 4, 4))
    # (i, k, j, sign): a_i b_k contributes sign to component j.
    for i, k, j, sign in (
        (0, 0, 0, 1), (1, 1, 0, -1), (2, 2, 0, -1), (3, 3, 0, -1),
        (0, 1, 1, 1), (1, 0, 1, 1), (2, 3, 1, 1), (3, 2, 1, -1),
        (0, 2, 2, 1), (1, 3, 2, -1), (2, 0, 2, 1), (3, 1, 2, 1),
        (0, 3, 3, 1), (1, 2, 3, 1), (2, 1, 3, -1), (3, 0, 3, 1),
    ):  # fmt: skip
        c[i, j, k] = sign
    return c


_HAMILTON = _hamilton_tensor()


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of scalar-first quaternions, shape (4,), or (N, 4) row by row (one
    einsum whatever N, for the mocap's whole flock at once)."""
    return np.einsum("...i,ijk,...k->...j", a, _HAMILTON, b)


def quat_from_rotation_vector(rv_rad: np.ndarray) -> np.ndarray:
    """The quaternion of a rotation by |rv| radians about rv, shape (4,), or (N, 4) for rotation
    vectors shape (N, 3); the zero vector gives the identity."""
    rv = np.asarray(rv_rad, dtype=float)
    half = 0.5 * np.sqrt(np.sum(rv * rv, axis=-1, keepdims=True))
    # sin(angle / 2) / angle = sinc(angle / 2 pi) / 2, numpy's sinc being sin(pi x) / (pi x)
    # with its limit 1 at 0: no special case for tiny angles.
    return np.concatenate([np.cos(half), rv * (0.5 * np.sinc(half / np.pi))], axis=-1)


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """q_ned_frd of ZYX Euler angles (yaw about down, then pitch, then roll), shape (4,)."""
    cr, sr = np.cos(0.5 * roll_rad), np.sin(0.5 * roll_rad)
    cp, sp = np.cos(0.5 * pitch_rad), np.sin(0.5 * pitch_rad)
    cy, sy = np.cos(0.5 * yaw_rad), np.sin(0.5 * yaw_rad)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def yaw_of(q_ned_frd: np.ndarray) -> float:
    """Heading (ZYX yaw) in radians, -pi..pi, clockwise from north seen from above."""
    w, x, y, z = np.asarray(q_ned_frd, dtype=float)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
