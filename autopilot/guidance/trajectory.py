"""Smooth straight-line legs and rate-limited heading: the building blocks of auto guidance.

A leg moves a "carrot" (the position setpoint) from its start to its end along a straight line with
a trapezoidal speed profile: it accelerates at a limited rate up to the cruise speed, and brakes so
that it arrives at the end with zero speed (sqrt(2 a d) profile). The carrot's speed is the
velocity feed-forward. Because the carrot stops on the end point, a vehicle that tracks it passes
the end point slowly and within the acceptance radius instead of overshooting it. The carrot also
waits for a vehicle that lags by more than `max_lead_m`, so a gust or a slow airframe never leaves
the setpoint far ahead (the controller would otherwise see a large step).

Arena NED, metres, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightcore.rotation import wrap_pi

_ARRIVED_M = 1e-6  # a carrot this close to the end point is on it (the profile tail is geometric)


@dataclass(frozen=True, slots=True)
class LegLimits:
    """Speed and acceleration limits of one leg (all > 0): m/s and m/s^2; max_lead_m: how far
    the carrot may run ahead of the vehicle (NAV_MAX_LEAD)."""

    speed_xy_mps: float
    speed_up_mps: float
    speed_down_mps: float
    accel_mps2: float
    max_lead_m: float

    def __post_init__(self) -> None:
        for name in ("speed_xy_mps", "speed_up_mps", "speed_down_mps", "accel_mps2", "max_lead_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"LegLimits.{name} must be finite and > 0, got {value}")


def _as_point(p: np.ndarray, what: str) -> np.ndarray:
    arr = np.asarray(p, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be a finite NED point of shape (3,), got {p!r}")
    return arr.copy()


class StraightLeg:
    """The carrot on one straight leg from start_ned_m to end_ned_m (both shape (3,))."""

    def __init__(self, start_ned_m: np.ndarray, end_ned_m: np.ndarray, limits: LegLimits) -> None:
        self.start_ned_m = _as_point(start_ned_m, "leg start")
        self.end_ned_m = _as_point(end_ned_m, "leg end")
        self.limits = limits
        delta = self.end_ned_m - self.start_ned_m
        self.length_m = float(np.linalg.norm(delta))
        self._dir = delta / self.length_m if self.length_m > 1e-9 else np.zeros(3)
        self._s_m = 0.0  # distance of the carrot along the leg
        self._speed_mps = 0.0
        self._accel_mps2 = 0.0
        self._speed_max_mps = self._max_speed_along(self._dir, limits)

    @staticmethod
    def _max_speed_along(direction: np.ndarray, lim: LegLimits) -> float:
        """Largest speed along `direction` whose horizontal and vertical parts keep the limits."""
        speed = math.inf
        horiz = math.hypot(direction[0], direction[1])
        if horiz > 1e-9:
            speed = min(speed, lim.speed_xy_mps / horiz)
        if direction[2] < -1e-9:  # NED: negative z is up
            speed = min(speed, lim.speed_up_mps / -direction[2])
        elif direction[2] > 1e-9:
            speed = min(speed, lim.speed_down_mps / direction[2])
        return 0.0 if math.isinf(speed) else speed

    def set_limits(self, limits: LegLimits) -> None:
        """Change speeds mid-leg (DO_CHANGE_SPEED); the carrot decelerates or speeds up smoothly."""
        self.limits = limits
        self._speed_max_mps = self._max_speed_along(self._dir, limits)

    @property
    def done(self) -> bool:
        """The carrot sits on the end point."""
        return self._s_m >= self.length_m - 1e-9

    @property
    def carrot_ned_m(self) -> np.ndarray:
        return self.start_ned_m + self._dir * self._s_m

    @property
    def velocity_ned_mps(self) -> np.ndarray:
        return self._dir * self._speed_mps

    @property
    def accel_ned_mps2(self) -> np.ndarray:
        """The carrot's acceleration over the last step (feed-forward), within accel_mps2."""
        return self._dir * self._accel_mps2

    def step(self, dt_s: float, vehicle_ned_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the carrot by dt_s; returns (position setpoint, velocity feed-forward)."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s}")
        lim = self.limits
        speed_before = self._speed_mps
        remaining = max(self.length_m - self._s_m, 0.0)
        # The braking speed of the discrete profile: v with v^2 = 2 a (remaining - v dt), i.e.
        # the sqrt(2 a d) curve evaluated where the carrot will be after this step. Evaluated at
        # the present point instead, the last steps would brake harder than accel_mps2.
        a_dt = lim.accel_mps2 * dt_s
        brake = -a_dt + math.sqrt(a_dt * a_dt + 2.0 * lim.accel_mps2 * remaining)
        target = min(self._speed_max_mps, brake)
        lead = float(np.linalg.norm(self.carrot_ned_m - np.asarray(vehicle_ned_m, dtype=float)))
        if lead > lim.max_lead_m:
            # Wait for the vehicle: fade the carrot's speed out between 1x and 2x the lead limit.
            target *= max(0.0, 2.0 - lead / lim.max_lead_m)
        if target > self._speed_mps:
            self._speed_mps = min(target, self._speed_mps + lim.accel_mps2 * dt_s)
        else:
            # Braking follows the sqrt profile exactly; it never asks more than accel_mps2.
            self._speed_mps = target
        self._s_m = min(self.length_m, self._s_m + self._speed_mps * dt_s)
        if self.length_m - self._s_m < _ARRIVED_M:
            self._s_m = self.length_m  # the discrete profile only approaches the end point
        if self.done:
            self._speed_mps = 0.0
        if dt_s > 0.0:
            accel = (self._speed_mps - speed_before) / dt_s
            self._accel_mps2 = max(-lim.accel_mps2, min(lim.accel_mps2, accel))
        return self.carrot_ned_m, self.velocity_ned_mps


class YawPlanner:
    """A heading setpoint that turns towards a target at a limited rate (rad, rad/s)."""

    def __init__(self, yaw_rad: float, rate_radps: float) -> None:
        if not (math.isfinite(yaw_rad) and math.isfinite(rate_radps) and rate_radps > 0.0):
            raise ValueError("YawPlanner needs a finite yaw and a positive finite rate")
        self.yaw_rad = float(wrap_pi(yaw_rad))
        self.target_rad = self.yaw_rad
        self.rate_radps = rate_radps

    def set_target(self, yaw_rad: float) -> None:
        if not math.isfinite(yaw_rad):
            raise ValueError(f"yaw target must be finite, got {yaw_rad}")
        self.target_rad = float(wrap_pi(yaw_rad))

    def step(self, dt_s: float) -> tuple[float, float]:
        """Advance by dt_s; returns (yaw setpoint rad, yaw-rate feed-forward rad/s)."""
        error = float(wrap_pi(self.target_rad - self.yaw_rad))
        max_step = self.rate_radps * dt_s
        if abs(error) <= max_step:
            self.yaw_rad = self.target_rad
            rate = error / dt_s if dt_s > 0 else 0.0
            return self.yaw_rad, 0.0 if abs(error) < 1e-12 else rate
        step = math.copysign(max_step, error)
        self.yaw_rad = float(wrap_pi(self.yaw_rad + step))
        return self.yaw_rad, step / dt_s
