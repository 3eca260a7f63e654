"""What the estimator tells the rest of the autopilot.

Arena-local NED world frame (origin on the arena floor centre), FRD body frame, SI units,
quaternions scalar-first [w, x, y, z] mapping FRD vectors into NED.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class EstimatorHealth:
    """Innovation test ratios (innovation^2 / (gate^2 * innovation variance); > 1 means rejected)
    of the latest update of each kind, and how many updates of each kind were rejected."""

    converged: bool = False
    mocap_ratio: float = 0.0
    mag_ratio: float = 0.0
    sonar_ratio: float = 0.0
    mocap_rejected: int = 0
    mag_rejected: int = 0
    sonar_rejected: int = 0
    mocap_age_s: float = float("inf")  # since the last mocap fused
    healthy: bool = False


@dataclass(frozen=True, slots=True)
class NavState:
    """The estimate at t_us.

    pos_ned_m, vel_ned_mps: shape (3,).
    q_ned_frd: attitude, shape (4,).
    euler_rad: roll, pitch, yaw (ZYX) of the same attitude, shape (3,).
    omega_frd_radps: bias-corrected body rates, shape (3,).
    accel_ned_mps2: bias-corrected acceleration in NED, gravity removed, shape (3,).
    gyro_bias_radps, accel_bias_mps2: estimated sensor biases, shape (3,).
    pos_var_m2, vel_var_m2ps2, att_var_rad2: covariance diagonals, shape (3,).
    """

    t_us: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_ned_frd: np.ndarray
    euler_rad: np.ndarray
    omega_frd_radps: np.ndarray
    accel_ned_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel_bias_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pos_var_m2: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    vel_var_m2ps2: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    att_var_rad2: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    health: EstimatorHealth = field(default_factory=EstimatorHealth)

    @property
    def yaw_rad(self) -> float:
        return float(self.euler_rad[2])
