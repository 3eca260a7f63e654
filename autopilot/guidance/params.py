"""Guidance parameters and the typed view of them that the pure guidance code takes.

Angles are declared in degrees (as PX4 declares them, for people) and converted to radians here,
once; everything past `GuidanceConfig` is SI.

The largest horizontal speed is the controller's MPC_XY_VEL_MAX (autopilot/control declares it):
guidance never asks for more than the controller will fly, and one limit has one home. Without
it (a commander tested alone) the cruise speed is the only limit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from autopilot.params import ParamGroup, ParamSpec

GUIDANCE_PARAMS = ParamGroup(
    ParamSpec("MPC_XY_CRUISE", 1.0, 0.05, 3.0, "m/s", "Horizontal cruise speed of auto legs"),
    ParamSpec("MPC_ACC_HOR", 1.0, 0.1, 5.0, "m/s2", "Horizontal acceleration of auto legs"),
    ParamSpec("MPC_Z_VEL_UP", 0.5, 0.05, 2.0, "m/s", "Climb speed of auto legs and takeoff"),
    ParamSpec("MPC_Z_VEL_DN", 0.5, 0.05, 2.0, "m/s", "Descent speed of auto legs"),
    ParamSpec("MPC_ACC_VERT", 1.0, 0.1, 5.0, "m/s2", "Vertical acceleration of auto legs"),
    ParamSpec("MPC_LAND_SPEED", 0.3, 0.05, 1.0, "m/s", "Descent speed below MPC_LAND_ALT"),
    ParamSpec("MPC_LAND_ALT", 1.0, 0.0, 6.0, "m", "Height above home where landing slows"),
    ParamSpec("MPC_YAWRAUTO_MAX", 45.0, 5.0, 360.0, "deg/s", "Yaw rate of auto heading changes"),
    ParamSpec("NAV_ACC_RAD", 0.305, 0.05, 2.0, "m", "Waypoint acceptance radius (3-D)"),
    ParamSpec("NAV_MAX_LEAD", 1.0, 0.1, 5.0, "m", "Setpoint lead over vehicle before it waits"),
    ParamSpec("MIS_TAKEOFF_ALT", 1.0, 0.2, 5.5, "m", "Default takeoff height above home"),
    ParamSpec("MIS_END_ACTION", 0.0, 0.0, 1.0, "enum", "After the last item: 0 hold, 1 land"),
    ParamSpec("MIS_YAW_MODE", 0.0, 0.0, 1.0, "enum", "Mission heading: 0 keep, 1 face the leg"),
    ParamSpec("RTL_RETURN_ALT", 1.5, 0.3, 5.5, "m", "Return height above home (climb if lower)"),
    ParamSpec("RTL_MIN_DIST", 0.5, 0.0, 5.0, "m", "Closer to home than this: land straight"),
    ParamSpec("MPC_VEL_MANUAL", 1.0, 0.1, 3.0, "m/s", "POSCTL horizontal speed at full stick"),
    ParamSpec("MPC_Z_VEL_MAN", 0.5, 0.1, 2.0, "m/s", "ALTCTL/POSCTL climb speed at full stick"),
    ParamSpec("MPC_MAN_TILT_MAX", 15.0, 1.0, 45.0, "deg", "MANUAL/STABILIZED tilt at full stick"),
    ParamSpec("MPC_MAN_Y_MAX", 90.0, 5.0, 360.0, "deg/s", "Yaw rate at full yaw stick"),
    ParamSpec("MPC_HOLD_DZ", 0.1, 0.0, 0.5, "norm", "Stick deadzone around centre"),
)


@dataclass(frozen=True, slots=True)
class GuidanceConfig:
    """GUIDANCE_PARAMS in SI units (m, m/s, m/s^2, rad, rad/s). No defaults here: build it
    with from_params (GUIDANCE_PARAMS.defaults() for the declared ones; without
    MPC_XY_VEL_MAX, speed_max_mps is unlimited)."""

    cruise_mps: float
    speed_max_mps: float
    accel_xy_mps2: float
    climb_mps: float
    descend_mps: float
    accel_z_mps2: float
    land_mps: float
    land_slow_alt_m: float
    yaw_rate_auto_radps: float
    acceptance_m: float
    max_lead_m: float
    takeoff_alt_m: float
    end_action_land: bool
    face_leg: bool
    return_alt_m: float
    return_min_dist_m: float
    manual_speed_mps: float
    manual_climb_mps: float
    manual_tilt_rad: float
    manual_yaw_rate_radps: float
    stick_deadzone: float

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> GuidanceConfig:
        return cls(
            cruise_mps=p["MPC_XY_CRUISE"],
            speed_max_mps=float(p["MPC_XY_VEL_MAX"]) if "MPC_XY_VEL_MAX" in p else math.inf,
            accel_xy_mps2=p["MPC_ACC_HOR"],
            climb_mps=p["MPC_Z_VEL_UP"],
            descend_mps=p["MPC_Z_VEL_DN"],
            accel_z_mps2=p["MPC_ACC_VERT"],
            land_mps=p["MPC_LAND_SPEED"],
            land_slow_alt_m=p["MPC_LAND_ALT"],
            yaw_rate_auto_radps=math.radians(p["MPC_YAWRAUTO_MAX"]),
            acceptance_m=p["NAV_ACC_RAD"],
            max_lead_m=p["NAV_MAX_LEAD"],
            takeoff_alt_m=p["MIS_TAKEOFF_ALT"],
            end_action_land=p["MIS_END_ACTION"] >= 0.5,
            face_leg=p["MIS_YAW_MODE"] >= 0.5,
            return_alt_m=p["RTL_RETURN_ALT"],
            return_min_dist_m=p["RTL_MIN_DIST"],
            manual_speed_mps=p["MPC_VEL_MANUAL"],
            manual_climb_mps=p["MPC_Z_VEL_MAN"],
            manual_tilt_rad=math.radians(p["MPC_MAN_TILT_MAX"]),
            manual_yaw_rate_radps=math.radians(p["MPC_MAN_Y_MAX"]),
            stick_deadzone=p["MPC_HOLD_DZ"],
        )
