"""Stick-driven modes: MANUAL_CONTROL sticks to setpoints.

Stick conventions (MANUAL_CONTROL, normalised by the endpoint): pitch +1 = stick forward (nose
down, fly forward), roll +1 = right, yaw +1 = clockwise seen from above, throttle 0..1 with 0.5 the
centre of ALTCTL/POSCTL.

- MANUAL: sticks to roll/pitch angle and collective, yaw stick to yaw *rate* (the gyro yaw-rate
  stabilisation of the paper's data-collection flights; no heading hold).
- STABILIZED: the same, with the heading held when the yaw stick is centred.
- ALTCTL: roll/pitch angle from the sticks, throttle to climb rate around a held altitude.
- POSCTL: sticks to horizontal velocity in the heading frame (slewed at MPC_ACC_HOR) and climb
  rate; centred sticks brake and hold position (the setpoint stops where it is).
NaN components of pos/vel setpoints mean "axis not position/velocity controlled".
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.commander_api import ManualInput
from autopilot.guidance.params import GuidanceConfig
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint
from flightcore.rotation import wrap_pi

_NAN2 = (math.nan, math.nan)


def check_sticks(sticks: ManualInput) -> str | None:
    """Why a stick input is unusable, or None."""
    for name in ("pitch", "roll", "yaw"):
        value = getattr(sticks, name)
        if not (math.isfinite(value) and -1.0 <= value <= 1.0):
            return f"manual {name} {value} outside -1..1"
    if not (math.isfinite(sticks.throttle) and 0.0 <= sticks.throttle <= 1.0):
        return f"manual throttle {sticks.throttle} outside 0..1"
    return None


def deadzone(x: float, dz: float) -> float:
    """Zero inside +-dz, rescaled to reach +-1 at full stick outside it."""
    if abs(x) <= dz:
        return 0.0
    return math.copysign((abs(x) - dz) / (1.0 - dz), x)


def centred_throttle(throttle: float, dz: float) -> float:
    """Throttle 0..1 as a -1..1 climb command, 0 around the centre (0.5)."""
    return deadzone(2.0 * throttle - 1.0, dz)


class StickModes:
    """State of the stick-driven modes (held heading, altitude and position setpoints)."""

    def __init__(self) -> None:
        self._yaw_sp = 0.0
        self._z_sp = 0.0
        self._xy_sp = np.zeros(2)
        self._v_xy = np.zeros(2)

    def reset(self, nav: NavState) -> None:
        """Hold what the vehicle has now: called on entering a stick mode."""
        self._yaw_sp = nav.yaw_rad
        self._z_sp = float(nav.pos_ned_m[2])
        self._xy_sp = np.array(nav.pos_ned_m[:2], dtype=float)
        self._v_xy = np.zeros(2)

    def _attitude(self, sticks: ManualInput, cfg: GuidanceConfig) -> tuple[float, float]:
        dz = cfg.stick_deadzone
        roll = deadzone(sticks.roll, dz) * cfg.manual_tilt_rad
        pitch = -deadzone(sticks.pitch, dz) * cfg.manual_tilt_rad
        return roll, pitch

    def _yaw(self, dt_s: float, sticks: ManualInput, cfg: GuidanceConfig) -> tuple[float, float]:
        rate = deadzone(sticks.yaw, cfg.stick_deadzone) * cfg.manual_yaw_rate_radps
        self._yaw_sp = float(wrap_pi(self._yaw_sp + rate * dt_s))
        return self._yaw_sp, rate

    def manual(self, sticks: ManualInput, cfg: GuidanceConfig) -> Setpoint:
        roll, pitch = self._attitude(sticks, cfg)
        rate = deadzone(sticks.yaw, cfg.stick_deadzone) * cfg.manual_yaw_rate_radps
        return Setpoint(
            roll_rad=roll, pitch_rad=pitch, thrust_frac=sticks.throttle, yaw_rate_radps=rate
        )

    def stabilized(
        self, dt_s: float, nav: NavState, sticks: ManualInput, cfg: GuidanceConfig
    ) -> Setpoint:
        roll, pitch = self._attitude(sticks, cfg)
        if deadzone(sticks.yaw, cfg.stick_deadzone) != 0.0:
            self._yaw_sp = nav.yaw_rad  # turning: hold whatever heading the turn ends on
        yaw, rate = self._yaw(dt_s, sticks, cfg)
        return Setpoint(
            roll_rad=roll,
            pitch_rad=pitch,
            thrust_frac=sticks.throttle,
            yaw_rad=yaw,
            yaw_rate_radps=rate,
        )

    def _climb(self, dt_s: float, nav: NavState, sticks: ManualInput, cfg: GuidanceConfig) -> float:
        vz = -centred_throttle(sticks.throttle, cfg.stick_deadzone) * cfg.manual_climb_mps
        z = self._z_sp + vz * dt_s
        # Do not let the altitude setpoint run away from a vehicle that cannot follow.
        z_now = float(nav.pos_ned_m[2])
        self._z_sp = float(np.clip(z, z_now - cfg.max_lead_m, z_now + cfg.max_lead_m))
        return vz

    def altctl(
        self, dt_s: float, nav: NavState, sticks: ManualInput, cfg: GuidanceConfig
    ) -> Setpoint:
        roll, pitch = self._attitude(sticks, cfg)
        vz = self._climb(dt_s, nav, sticks, cfg)
        yaw, rate = self._yaw(dt_s, sticks, cfg)
        return Setpoint(
            pos_ned_m=np.array([*_NAN2, self._z_sp]),
            vel_ned_mps=np.array([*_NAN2, vz]),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            yaw_rate_radps=rate,
        )

    def posctl(
        self, dt_s: float, nav: NavState, sticks: ManualInput, cfg: GuidanceConfig
    ) -> Setpoint:
        dz = cfg.stick_deadzone
        fwd = deadzone(sticks.pitch, dz) * cfg.manual_speed_mps
        right = deadzone(sticks.roll, dz) * cfg.manual_speed_mps
        c, s = math.cos(self._yaw_sp), math.sin(self._yaw_sp)
        v_target = np.array([fwd * c - right * s, fwd * s + right * c])
        # Slew the stick velocity at the horizontal acceleration limit: a stick snapped to full
        # (or back to centre) gives a smooth speed-up (or a braking stop), not a velocity step.
        dv = v_target - self._v_xy
        dv_norm = float(np.linalg.norm(dv))
        dv_max = cfg.accel_xy_mps2 * dt_s
        if dv_norm > dv_max:
            dv *= dv_max / dv_norm
        v_xy = self._v_xy + dv
        accel_xy = dv / dt_s if dt_s > 0.0 else np.zeros(2)
        self._v_xy = v_xy
        xy = self._xy_sp + v_xy * dt_s
        lag = xy - np.asarray(nav.pos_ned_m[:2], dtype=float)
        lag_norm = float(np.linalg.norm(lag))
        if lag_norm > cfg.max_lead_m:
            xy = np.asarray(nav.pos_ned_m[:2], dtype=float) + lag * (cfg.max_lead_m / lag_norm)
        self._xy_sp = xy
        vz = self._climb(dt_s, nav, sticks, cfg)
        yaw, rate = self._yaw(dt_s, sticks, cfg)
        return Setpoint(
            pos_ned_m=np.array([*self._xy_sp, self._z_sp]),
            vel_ned_mps=np.array([*v_xy, vz]),
            accel_ned_mps2=np.array([*accel_xy, 0.0]),
            yaw_rad=yaw,
            yaw_rate_radps=rate,
        )
