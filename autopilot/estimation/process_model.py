"""The 6-DoF strapdown process model of the navigation filter, for a stack of sigma points.

State vector (15,), arena NED / FRD, SI units:
    [0:3]   pos_ned_m
    [3:6]   vel_ned_mps
    [6:9]   att_err_rad   rotation vector δθ of the attitude about the reference quaternion
                          q_ref carried beside the filter: q_ned_frd = q_ref ⊗ exp(δθ) (body axes)
    [9:12]  gyro_bias_radps
    [12:15] accel_bias_mps2

The IMU is the control input: the gyro (minus bias) turns the attitude, the accelerometer
(specific force, minus bias) rotated into NED plus gravity accelerates the body.
"""

from __future__ import annotations

import numpy as np

from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import (
    quat_conjugate,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_rotmat,
    rotvec_from_quat,
)

STATE_DIM = 15
POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
GYRO_BIAS = slice(9, 12)
ACCEL_BIAS = slice(12, 15)

GRAVITY_NED_MPS2 = np.array([0.0, 0.0, STANDARD_GRAVITY_MPS2])


def sigma_attitudes(sigmas: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """q_ned_frd of each sigma point, shape (N, 15) -> (N, 4)."""
    return quat_multiply(q_ref, quat_from_rotvec(sigmas[:, ATT]))


def propagate_reference(
    q_ref: np.ndarray, gyro_frd_radps: np.ndarray, gyro_bias_radps: np.ndarray, dt_s: float
) -> np.ndarray:
    """The reference attitude turned by the mean bias-corrected gyro over dt_s, shape (4,)."""
    return quat_normalize(
        quat_multiply(q_ref, quat_from_rotvec((gyro_frd_radps - gyro_bias_radps) * dt_s))
    )


def propagate_sigmas(
    sigmas: np.ndarray,
    dt_s: float,
    q_ref: np.ndarray,
    q_ref_next: np.ndarray,
    gyro_frd_radps: np.ndarray,
    accel_frd_mps2: np.ndarray,
) -> np.ndarray:
    """Each sigma point (N, 15) carried over dt_s by the IMU sample; returns (N, 15).

    q_ref is the reference attitude the input δθ are taken about, q_ref_next the one the output
    δθ are expressed about (so the filter's mean error stays near zero).
    Velocity and position use the specific force at the start attitude (first order: at 100 Hz
    and the rates of this airframe the error is far below the accelerometer noise).
    """
    q = sigma_attitudes(sigmas, q_ref)
    r_ned_frd = quat_to_rotmat(q)
    specific_force_frd = accel_frd_mps2 - sigmas[:, ACCEL_BIAS]
    accel_ned = np.einsum("nij,nj->ni", r_ned_frd, specific_force_frd) + GRAVITY_NED_MPS2
    omega_frd = gyro_frd_radps - sigmas[:, GYRO_BIAS]
    q_next = quat_multiply(q, quat_from_rotvec(omega_frd * dt_s))

    out = np.empty_like(sigmas)
    out[:, POS] = sigmas[:, POS] + sigmas[:, VEL] * dt_s + 0.5 * accel_ned * dt_s**2
    out[:, VEL] = sigmas[:, VEL] + accel_ned * dt_s
    out[:, ATT] = rotvec_from_quat(quat_multiply(quat_conjugate(q_ref_next), q_next))
    out[:, GYRO_BIAS] = sigmas[:, GYRO_BIAS]
    out[:, ACCEL_BIAS] = sigmas[:, ACCEL_BIAS]
    return out


def process_noise(
    dt_s: float,
    gyro_noise: float,
    accel_noise: float,
    gyro_bias_walk: float,
    accel_bias_walk: float,
) -> np.ndarray:
    """Discrete process-noise covariance Q (15, 15) for one step of dt_s.

    gyro_noise rad/s/sqrt(Hz), accel_noise m/s^2/sqrt(Hz) (white noise densities: angle and
    velocity random walks), gyro_bias_walk rad/s^2/sqrt(Hz), accel_bias_walk m/s^3/sqrt(Hz)
    (bias random walks). Velocity noise enters position through the integral (the dt^3/3 and
    dt^2/2 terms of the integrated random walk) so Q stays consistent at any step size.
    """
    q = np.zeros((STATE_DIM, STATE_DIM))
    va = accel_noise**2
    for i in range(3):
        p, v = POS.start + i, VEL.start + i
        q[p, p] = va * dt_s**3 / 3.0
        q[p, v] = q[v, p] = va * dt_s**2 / 2.0
        q[v, v] = va * dt_s
    idx = np.arange(3)
    q[ATT.start + idx, ATT.start + idx] = gyro_noise**2 * dt_s
    q[GYRO_BIAS.start + idx, GYRO_BIAS.start + idx] = gyro_bias_walk**2 * dt_s
    q[ACCEL_BIAS.start + idx, ACCEL_BIAS.start + idx] = accel_bias_walk**2 * dt_s
    return q
