"""Attitude geometry of the cascade: tilt from a desired acceleration, and the body-rate setpoint
that turns the current attitude towards a desired one with tilt before yaw.

Frames: arena NED, body FRD, quaternions [w, x, y, z] mapping FRD into NED (flightcore.rotation).
The kernels take components (Python floats for one vehicle or (N,) columns for a batch) and an
`ops` namespace (autopilot.control.elementwise).
"""

from __future__ import annotations

import math

from autopilot.control.elementwise import Ops, Value


def tilt_from_accel(
    ops: Ops, ax: Value, ay: Value, az: Value, yaw: Value, tan_tilt_max: Value, gravity_mps2: float
) -> tuple[Value, Value, Value, Value]:
    """Roll and pitch (rad) that point the rotor thrust (body -z) along the specific force
    f = a_sp - g needed for the acceleration setpoint (ax, ay, az: NED, m/s^2) at heading yaw.

    The horizontal part of f is scaled down so the tilt stays within the tilt limit (given as
    its tangent; vertical before horizontal). Returns roll, pitch, the vertical specific force
    asked for (NED z, m/s^2), and whether the tilt limit cut the horizontal part.
    """
    # Never ask for thrust pointing down: keep at least a tenth of g upwards.
    fz = ops.minimum(az - gravity_mps2, -0.1 * gravity_mps2)
    horizontal = ops.sqrt(ax * ax + ay * ay)
    limit = -fz * tan_tilt_max
    limited = horizontal > limit
    # Exactly 1 where the tilt is within the limit.
    scale = limit / ops.maximum(horizontal, limit)
    fx, fy = ax * scale, ay * scale
    # The desired body z axis in NED is -f / |f|; in the heading frame it is [cos(roll)
    # sin(pitch), -sin(roll), cos(roll) cos(pitch)] for R = Rz(yaw) Ry(pitch) Rx(roll).
    neg_norm = -ops.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / neg_norm, fy / neg_norm, fz / neg_norm
    c, s = ops.cos(yaw), ops.sin(yaw)
    heading_x = c * zx + s * zy
    heading_y = c * zy - s * zx
    roll = ops.arcsin(ops.minimum(ops.maximum(-heading_y, -1.0), 1.0))
    pitch = ops.arctan2(heading_x, zz)
    return roll, pitch, fz, limited


def yaw_share(gains_per_s: tuple[float, float, float]) -> tuple[float, float]:
    """For attitude gains (roll, pitch, yaw) in 1/s: the share of the yaw error that enters the
    tilt-first target (yaw gain / mean roll-pitch gain, within 0..1) and the gain to apply to
    the yaw part of the resulting error (the yaw gain over that share, which already scaled it)."""
    g_roll, g_pitch, g_yaw = gains_per_s
    k_tilt = 0.5 * (g_roll + g_pitch)
    weight = min(max(g_yaw / k_tilt, 0.0), 1.0) if k_tilt > 0.0 else 1.0
    return weight, g_yaw / weight if weight > 1e-4 else g_yaw


def attitude_rate_setpoint(
    ops: Ops,
    q: tuple[Value, Value, Value, Value],
    roll_sp: Value,
    pitch_sp: Value,
    yaw_sp: Value,
    yaw_weight: Value,
    gains: tuple[Value, Value, Value],
) -> tuple[Value, Value, Value]:
    """Body-rate setpoint (rad/s, FRD: p, q, r) turning attitude q (q_ned_frd components w, x,
    y, z) towards the desired roll, pitch, yaw.

    Tilt first: the desired attitude is split into the rotation that aligns the thrust axis and
    a remaining rotation about it; the yaw part is applied only in the proportion yaw_weight
    (yaw_share()), so a large heading error never drags the thrust axis away. gains: the
    proportional gains for roll, pitch and the weighted yaw (yaw_share()), 1/s.

    Worked in the current body frame: with q_rel = q* ⊗ q_des (the desired attitude seen from
    the body) and z_rel its thrust axis, the tilt is the shortest rotation q_b from e_z to z_rel,
    the yaw rest is q_b* ⊗ q_rel (about z only), and the error is q_b ⊗ (the weighted part of the
    yaw rest) — the same rotations as q_tilt = q_b,ned ⊗ q in NED, at a fraction of the cost.
    """
    w, x, y, z = q
    half_roll, half_pitch, half_yaw = 0.5 * roll_sp, 0.5 * pitch_sp, 0.5 * yaw_sp
    cr, sr = ops.cos(half_roll), ops.sin(half_roll)
    cp, sp = ops.cos(half_pitch), ops.sin(half_pitch)
    cy, sy = ops.cos(half_yaw), ops.sin(half_yaw)
    # q_des of the ZYX Euler angles.
    dw = cr * cp * cy + sr * sp * sy
    dx = sr * cp * cy - cr * sp * sy
    dy = cr * sp * cy + sr * cp * sy
    dz = cr * cp * sy - sr * sp * cy
    # q_rel = q* ⊗ q_des.
    rw = w * dw + x * dx + y * dy + z * dz
    rx = w * dx - x * dw - y * dz + z * dy
    ry = w * dy + x * dz - y * dw - z * dx
    rz = w * dz - x * dy + y * dx - z * dw
    # Its thrust axis (R(q_rel) e_z), and the shortest rotation from e_z onto it:
    # [1 + e_z . z_rel, e_z x z_rel] normalised, whose z component is 0.
    z_rel_x = 2.0 * (rx * rz + rw * ry)
    z_rel_y = 2.0 * (ry * rz - rw * rx)
    z_rel_z = 1.0 - 2.0 * (rx * rx + ry * ry)
    bw, bx, by = 1.0 + z_rel_z, -z_rel_y, z_rel_x
    # Opposite axes (asked to turn upside down): a half turn about body y (any axis normal to
    # z would do). The floor keeps that row from dividing by zero.
    opposite = z_rel_z < -0.999999
    if ops.any(opposite):
        bw, bx, by = (
            ops.where(opposite, 0.0, bw),
            ops.where(opposite, 0.0, bx),
            ops.where(opposite, 1.0, by),
        )
    norm = ops.maximum(ops.sqrt(bw * bw + bx * bx + by * by), 1e-300)
    bw, bx, by = bw / norm, bx / norm, by / norm
    # The yaw rest q_b* ⊗ q_rel (w and z components), its angle within [-pi, pi].
    rest_w = bw * rw + bx * rx + by * ry
    rest_z = bw * rz - bx * ry + by * rx
    yaw_angle = 2.0 * ops.arctan2(rest_z, rest_w)
    yaw_angle = yaw_angle - math.tau * ops.round(yaw_angle / math.tau)
    half = 0.5 * yaw_weight * yaw_angle
    c, s = ops.cos(half), ops.sin(half)
    # q_err = q_b ⊗ [cos(half), 0, 0, sin(half)]: its scalar part bw*c >= 0 (|half| <= pi/2), so
    # it is already the short way round. The rate setpoint is gain * 2 * q_err's vector part.
    g_roll, g_pitch, g_yaw = gains
    return (
        g_roll * (2.0 * (bx * c + by * s)),
        g_pitch * (2.0 * (by * c - bx * s)),
        g_yaw * (2.0 * (bw * s)),
    )
