"""What guidance asks of the controller.

Each field is optional; which are set says which loops are closed: a position setpoint closes
position, velocity and attitude loops (vel_ned_mps then acts as feed-forward); a velocity setpoint
leaves position open; attitude setpoints (manual and stabilised flight) leave velocity open.
Arena NED, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Setpoint:
    pos_ned_m: np.ndarray | None = None
    vel_ned_mps: np.ndarray | None = None
    accel_ned_mps2: np.ndarray | None = None  # feed-forward
    yaw_rad: float | None = None
    yaw_rate_radps: float | None = None
    # Stabilised / manual flight: attitude and collective straight from the sticks.
    roll_rad: float | None = None
    pitch_rad: float | None = None
    thrust_frac: float | None = None  # 0..1 of the collective range
    # True: motors stopped (disarmed or idle on the ground); the controller resets its integrators.
    idle: bool = False
