"""Ground truth of one simulated helicopter, in SI units and arena frames.

This is what the dynamics give the sensor models, the mocap simulation, crash detection and the
truth log. It never reaches an autopilot directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.nav_state import EstimatorHealth, NavState
from flightcore.rotation import quat_to_euler


@dataclass(frozen=True, slots=True)
class TruthState:
    """One helicopter at sim time t_us.

    pos_ned_m: centre of gravity in arena NED (origin on the floor centre; z < 0 above the floor).
    vel_ned_mps: velocity of the CG in NED.
    q_ned_frd: attitude quaternion [w, x, y, z] mapping FRD into NED.
    omega_frd_radps: body rates p, q, r.
    accel_frd_mps2: specific force at the CG in body axes (what an ideal accelerometer reads).
    rotor_speed_radps: (upper, lower).
    on_ground: any ground contact point compressed.
    """

    t_us: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_ned_frd: np.ndarray
    omega_frd_radps: np.ndarray
    accel_frd_mps2: np.ndarray
    rotor_speed_radps: tuple[float, float]
    on_ground: bool
    power_w: float = 0.0  # electrical power the motors draw


def perfect_nav(truth: TruthState) -> NavState:
    """The truth as a flawless estimator would report it: for flying a controller on truth
    (controller tuning, estimator evaluation flights), never for the flying autopilot."""
    return NavState(
        t_us=truth.t_us,
        pos_ned_m=truth.pos_ned_m,
        vel_ned_mps=truth.vel_ned_mps,
        q_ned_frd=truth.q_ned_frd,
        euler_rad=quat_to_euler(truth.q_ned_frd),
        omega_frd_radps=truth.omega_frd_radps,
        health=EstimatorHealth(converged=True, healthy=True, mocap_age_s=0.0),
    )
