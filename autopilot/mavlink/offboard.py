"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT -> Setpoint in arena NED.

type_mask (POSITION_TARGET_TYPEMASK) says which fields to ignore. Position, velocity and
acceleration are each taken as a whole vector or not at all: the controller closes a loop per
vector, so a half-given vector (x and y but not z) is refused rather than guessed at. Frames:
LOCAL_NED (arena NED), LOCAL_OFFSET_NED (position relative to the vehicle, NED axes), BODY_NED
(position as LOCAL_NED; velocity and acceleration in heading-aligned axes, as ArduPilot and
MAVProxy's `velocity` use it) and BODY_OFFSET_NED (position relative to the vehicle in heading
axes, yaw relative to the current heading).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.mavlink import units
from autopilot.setpoint import Setpoint
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin

_POS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_VEL = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_ACC = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_FORCE = mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET
_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE

LOCAL_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
GLOBAL_FRAMES = (
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)

# Far beyond any arena, near enough that a wrong unit (mm for m, deg for rad) is caught.
MAX_POSITION_M = 1000.0
MAX_SPEED_MPS = 20.0
MAX_ACCEL_MPS2 = 50.0
MAX_YAW_RATE_RADPS = 10.0


class SetpointError(ValueError):
    """A setpoint message refused; nothing was given to the commander."""


def _vector(
    mask: int, bits: int, values: tuple[float, float, float], name: str, limit: float
) -> np.ndarray | None:
    ignored = mask & bits
    if ignored == bits:
        return None
    if ignored:
        raise SetpointError(f"{name}: give all three axes or none (type_mask {mask:#x})")
    v = np.array(values, dtype=float)
    if not np.all(np.isfinite(v)):
        raise SetpointError(f"{name} {v} is not finite")
    if np.any(np.abs(v) > limit):
        raise SetpointError(f"{name} {v} beyond {limit:g}")
    return v


def _yaws(mask: int, yaw: float, yaw_rate: float) -> tuple[float | None, float | None]:
    yaw_rad = None if mask & _YAW else float(yaw)
    rate = None if mask & _YAW_RATE else float(yaw_rate)
    if yaw_rad is not None and not (math.isfinite(yaw_rad) and abs(yaw_rad) <= 4 * math.pi):
        raise SetpointError(f"yaw {yaw_rad} rad refused")
    if rate is not None and not (math.isfinite(rate) and abs(rate) <= MAX_YAW_RATE_RADPS):
        raise SetpointError(f"yaw rate {rate} rad/s refused")
    return yaw_rad, rate


def _heading_rotation(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _check_mask(mask: int) -> None:
    # FORCE_SET only means something with accelerations given: MAVProxy's `velocity` and
    # `position` set it beside all three acceleration-ignore bits (type_mask 4039 / 3576), and
    # ArduPilot disregards it there too.
    if mask & _FORCE and mask & _ACC != _ACC:
        raise SetpointError("force setpoints are not supported")
    if mask & _POS == _POS and mask & _VEL == _VEL and mask & _ACC == _ACC:
        raise SetpointError(f"type_mask {mask:#x} ignores position, velocity and acceleration")


def local_setpoint(
    msg: mavlink.MAVLink_set_position_target_local_ned_message,
    pos_ned_m: np.ndarray,
    yaw_rad: float,
) -> Setpoint:
    """The setpoint a SET_POSITION_TARGET_LOCAL_NED asks for, in arena NED.

    pos_ned_m, yaw_rad: the vehicle's current estimate, for the offset and body frames."""
    mask, frame = msg.type_mask, msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        raise SetpointError(f"frame {frame} not supported for local setpoints")
    _check_mask(mask)
    pos = _vector(mask, _POS, (msg.x, msg.y, msg.z), "position", MAX_POSITION_M)
    vel = _vector(mask, _VEL, (msg.vx, msg.vy, msg.vz), "velocity", MAX_SPEED_MPS)
    acc = _vector(mask, _ACC, (msg.afx, msg.afy, msg.afz), "acceleration", MAX_ACCEL_MPS2)
    yaw, yaw_rate = _yaws(mask, msg.yaw, msg.yaw_rate)
    heading = _heading_rotation(yaw_rad)
    if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        vel = None if vel is None else heading @ vel
        acc = None if acc is None else heading @ acc
    if pos is not None and frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
        pos = np.asarray(pos_ned_m, dtype=float) + pos
    elif pos is not None and frame == mavlink.MAV_FRAME_BODY_OFFSET_NED:
        pos = np.asarray(pos_ned_m, dtype=float) + heading @ pos
    if yaw is not None and frame == mavlink.MAV_FRAME_BODY_OFFSET_NED:
        yaw = yaw_rad + yaw
    if yaw is not None:
        yaw = math.remainder(yaw, 2 * math.pi)
    return Setpoint(
        pos_ned_m=pos, vel_ned_mps=vel, accel_ned_mps2=acc, yaw_rad=yaw, yaw_rate_radps=yaw_rate
    )


def global_setpoint(
    msg: mavlink.MAVLink_set_position_target_global_int_message,
    origin: GeodeticOrigin,
    home_alt_m: float,
) -> Setpoint:
    """The setpoint a SET_POSITION_TARGET_GLOBAL_INT asks for, in arena NED.

    home_alt_m: home's altitude above the ellipsoid, for the relative-altitude frames."""
    mask, frame = msg.type_mask, msg.coordinate_frame
    if frame not in GLOBAL_FRAMES:
        raise SetpointError(f"frame {frame} not supported for global setpoints")
    _check_mask(mask)
    pos = None
    ignored = mask & _POS
    if ignored and ignored != _POS:
        raise SetpointError(f"position: give all three axes or none (type_mask {mask:#x})")
    if not ignored:
        lat = units.deg_from_deg_e7(msg.lat_int)
        lon = units.deg_from_deg_e7(msg.lon_int)
        alt = float(msg.alt)
        if not math.isfinite(alt):
            raise SetpointError(f"altitude {alt} is not finite")
        if frame in (
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ):
            alt += home_alt_m
        try:
            pos = origin.to_ned(lat, lon, alt)
        except ValueError as exc:
            raise SetpointError(str(exc)) from None
        if np.any(np.abs(pos) > MAX_POSITION_M):
            raise SetpointError(f"position {pos} m from the arena origin is too far")
    vel = _vector(mask, _VEL, (msg.vx, msg.vy, msg.vz), "velocity", MAX_SPEED_MPS)
    acc = _vector(mask, _ACC, (msg.afx, msg.afy, msg.afz), "acceleration", MAX_ACCEL_MPS2)
    yaw, yaw_rate = _yaws(mask, msg.yaw, msg.yaw_rate)
    if yaw is not None:
        yaw = math.remainder(yaw, 2 * math.pi)
    return Setpoint(
        pos_ned_m=pos, vel_ned_mps=vel, accel_ned_mps2=acc, yaw_rad=yaw, yaw_rate_radps=yaw_rate
    )


def target_type_mask(sp: Setpoint) -> int:
    """POSITION_TARGET_LOCAL_NED's type_mask for what a setpoint sets."""
    mask = 0
    if sp.pos_ned_m is None:
        mask |= _POS
    if sp.vel_ned_mps is None:
        mask |= _VEL
    if sp.accel_ned_mps2 is None:
        mask |= _ACC
    if sp.yaw_rad is None:
        mask |= _YAW
    if sp.yaw_rate_radps is None:
        mask |= _YAW_RATE
    return mask
