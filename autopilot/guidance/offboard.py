"""Offboard setpoint stream: validation, freshness and the PX4 entry rule.

PX4 engages offboard once a setpoint is fresh, no older than 1/COM_OF_RATE_MIN (0.5 s at its
2 Hz), so MAVSDK's documented start (one set_velocity_ned, then start()) is accepted at once; a
stream must then keep coming, or the COM_OF_LOSS_T failsafe (failsafe.py) takes the vehicle out
of OFFBOARD. Times are t_us of the autopilot.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.params import ParamGroup, ParamSpec
from autopilot.setpoint import Setpoint

OFFBOARD_PARAMS = ParamGroup(
    ParamSpec("COM_OF_RATE_MIN", 2.0, 0.5, 50.0, "Hz", "Setpoint rate needed to enter OFFBOARD"),
)


def setpoint_problem(sp: Setpoint) -> str | None:
    """Why an offboard setpoint is unusable (short text), or None when it is fine: every field
    that is set must be finite with the right shape, and at least one must be set."""
    vectors = {"position": sp.pos_ned_m, "velocity": sp.vel_ned_mps, "accel": sp.accel_ned_mps2}
    scalars = {
        "yaw": sp.yaw_rad,
        "yaw rate": sp.yaw_rate_radps,
        "roll": sp.roll_rad,
        "pitch": sp.pitch_rad,
        "thrust": sp.thrust_frac,
    }
    if sp.idle:
        # Stopping the motors is disarm's or termination's job, never a setpoint stream's.
        return "offboard idle refused"
    any_set = False
    for name, vec in vectors.items():
        if vec is None:
            continue
        arr = np.asarray(vec, dtype=float)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            return f"offboard {name} not finite (3,)"
        any_set = True
    for name, value in scalars.items():
        if value is None:
            continue
        if not math.isfinite(value):
            return f"offboard {name} not finite"
        any_set = True
    if sp.thrust_frac is not None and not 0.0 <= sp.thrust_frac <= 1.0:
        return "offboard thrust outside 0..1"
    if not any_set:
        return "offboard setpoint empty"
    return None


class OffboardStream:
    """The latest offboard setpoint and when it arrived."""

    def __init__(self) -> None:
        self.latest: Setpoint | None = None
        self.last_t_us: int | None = None

    def push(self, t_us: int, sp: Setpoint) -> str | None:
        """Store a setpoint; returns why it was refused (and stores nothing), or None."""
        why = setpoint_problem(sp)
        if why is not None:
            return why
        if self.last_t_us is not None and t_us < self.last_t_us:
            return "offboard setpoint older than last"
        self.last_t_us, self.latest = int(t_us), sp
        return None

    def age_s(self, t_us: int) -> float:
        return math.inf if self.last_t_us is None else (t_us - self.last_t_us) * 1e-6

    def fresh_for_entry(self, t_us: int, min_rate_hz: float) -> bool:
        """A setpoint no older than 1/min_rate_hz (one is enough, as in PX4)."""
        return self.last_t_us is not None and (t_us - self.last_t_us) <= 1e6 / min_rate_hz
