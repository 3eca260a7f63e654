"""Attitude geometry of the cascade: tilt from a desired acceleration, and the body-rate setpoint
that turns the current attitude towards a desired one with tilt before yaw.

Frames: arena NED, body FRD, quaternions [w, x, y, z] mapping FRD into NED (flightcore.rotation).
"""

from __future__ import annotations

import math

import numpy as np

from flightcore.rotation import (
    quat_conjugate,
    quat_from_euler,
    quat_multiply,
    quat_normalize,
    quat_to_rotmat,
)


def tilt_from_accel(
    accel_sp_ned_mps2: np.ndarray, yaw_rad: float, tilt_max_rad: float, gravity_mps2: float
) -> tuple[float, float, np.ndarray, bool]:
    """Roll and pitch (rad) that point the rotor thrust (body -z) along the specific force
    f = a_sp - g needed for the acceleration setpoint (NED, m/s^2) at heading yaw_rad.

    The horizontal part of f is scaled down so the tilt stays within tilt_max_rad (vertical
    before horizontal). Returns roll, pitch, the specific force actually asked for (NED, (3,)),
    and whether the tilt limit cut it.
    """
    f = np.asarray(accel_sp_ned_mps2, dtype=float) - np.array([0.0, 0.0, gravity_mps2])
    # Never ask for thrust pointing down: keep at least a tenth of g upwards.
    f[2] = min(f[2], -0.1 * gravity_mps2)
    horizontal = math.hypot(f[0], f[1])
    limit = -f[2] * math.tan(tilt_max_rad)
    limited = horizontal > limit
    if limited:
        f[:2] *= limit / horizontal
    z_body_ned = -f / np.linalg.norm(f)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    # The desired body z axis in the heading frame: [cos(roll) sin(pitch), -sin(roll),
    # cos(roll) cos(pitch)] for R = Rz(yaw) Ry(pitch) Rx(roll).
    zx = c * z_body_ned[0] + s * z_body_ned[1]
    zy = -s * z_body_ned[0] + c * z_body_ned[1]
    roll = math.asin(max(-1.0, min(1.0, -zy)))
    pitch = math.atan2(zx, z_body_ned[2])
    return roll, pitch, f, limited


def _quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The shortest rotation taking unit vector a onto unit vector b (same frame)."""
    cross = np.cross(a, b)
    dot = float(np.dot(a, b))
    if dot < -0.999999:
        # Opposite vectors: any perpendicular axis; pick one not parallel to a.
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.array([0.0, *axis])
    return quat_normalize(np.array([1.0 + dot, *cross]))


def attitude_rate_setpoint(
    q_ned_frd: np.ndarray,
    roll_sp_rad: float,
    pitch_sp_rad: float,
    yaw_sp_rad: float,
    gains_per_s: np.ndarray,
) -> np.ndarray:
    """Body-rate setpoint (rad/s, FRD, (3,)) turning q_ned_frd towards the desired attitude.

    Tilt first: the desired attitude is split into the rotation that aligns the thrust axis and
    a remaining rotation about it; the yaw part is applied only in the proportion
    yaw gain / roll-pitch gain, so a large heading error never drags the thrust axis away.
    gains_per_s: proportional gains (roll, pitch, yaw), 1/s.
    """
    q = np.asarray(q_ned_frd, dtype=float)
    q_des = quat_from_euler(roll_sp_rad, pitch_sp_rad, yaw_sp_rad)
    z_now = quat_to_rotmat(q)[:, 2]
    z_des = quat_to_rotmat(q_des)[:, 2]
    q_tilt_des = quat_multiply(_quat_between(z_now, z_des), q)  # thrust axis aligned, yaw kept
    q_yaw_rest = quat_multiply(quat_conjugate(q_tilt_des), q_des)  # about body z only
    yaw_angle = 2.0 * math.atan2(q_yaw_rest[3], q_yaw_rest[0])
    yaw_angle = math.remainder(yaw_angle, 2.0 * math.pi)
    k_tilt = 0.5 * (gains_per_s[0] + gains_per_s[1])
    weight = min(max(gains_per_s[2] / k_tilt, 0.0), 1.0) if k_tilt > 0.0 else 1.0
    half = 0.5 * weight * yaw_angle
    q_target = quat_multiply(q_tilt_des, np.array([math.cos(half), 0.0, 0.0, math.sin(half)]))
    q_err = quat_multiply(quat_conjugate(q), q_target)
    if q_err[0] < 0.0:
        q_err = -q_err
    err = 2.0 * q_err[1:]
    gains = np.array(gains_per_s, dtype=float)
    if weight > 1e-4:
        gains[2] /= weight  # the weighting already scaled the yaw error down
    return gains * err
