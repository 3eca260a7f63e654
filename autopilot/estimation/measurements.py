"""Measurement functions of the navigation filter, each for a stack of sigma points (N, 15).

Each returns the predicted measurement of every sigma point, shape (N, m). The state layout is the
one of autopilot.estimation.process_model.
"""

from __future__ import annotations

import numpy as np

from autopilot.estimation.process_model import GYRO_BIAS, POS, VEL, sigma_attitudes
from flightcore.rotation import (
    quat_from_rotvec,
    quat_multiply,
    quat_to_rotmat,
    rotate_ned_to_frd,
    wrap_pi,
    yaw_from_quat,
)

MOCAP_DIM = 4  # north, east, down (m), yaw residual (rad)
MAG_DIM = 3
SONAR_DIM = 1


def mocap_h(
    sigmas: np.ndarray,
    q_ref: np.ndarray,
    yaw_meas_rad: float,
    latency_s: float,
    gyro_frd_radps: np.ndarray,
) -> np.ndarray:
    """Mocap position and yaw as they were latency_s ago, (N, 4).

    Position is taken back along the velocity and attitude back along the bias-corrected body
    rate by the measurement's latency (first order: the delay is a few ms, yet at 1 m/s and
    0.6 rad/s it would otherwise bias position by mm and yaw by a quarter degree). Yaw is returned
    as the wrapped difference to the measured yaw, so the measurement it is compared with is 0
    and the unscented mean never averages across +-pi.
    """
    pos = sigmas[:, POS] - sigmas[:, VEL] * latency_s
    omega_frd = gyro_frd_radps - sigmas[:, GYRO_BIAS]
    q_then = quat_multiply(sigma_attitudes(sigmas, q_ref), quat_from_rotvec(-omega_frd * latency_s))
    return np.column_stack((pos, wrap_pi(yaw_from_quat(q_then) - yaw_meas_rad)))


def mag_h(sigmas: np.ndarray, q_ref: np.ndarray, mag_ref_ned_gauss: np.ndarray) -> np.ndarray:
    """The reference field (NED, gauss) in body axes, (N, 3)."""
    return rotate_ned_to_frd(sigma_attitudes(sigmas, q_ref), mag_ref_ned_gauss)


def sonar_h(sigmas: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Slant range (m) along body down to the arena floor (z = 0), (N, 1).

    range = height / (cos roll cos pitch), and cos roll cos pitch is R_ned_frd[2, 2]; a sigma
    point below the floor sees range 0.
    """
    cos_tilt = quat_to_rotmat(sigma_attitudes(sigmas, q_ref))[:, 2, 2]
    height_m = np.maximum(-sigmas[:, POS.start + 2], 0.0)
    return (height_m / np.maximum(cos_tilt, 1e-3))[:, None]
