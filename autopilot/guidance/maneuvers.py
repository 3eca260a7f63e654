"""Auto manoeuvres: hold, go-to, takeoff, land and return, each a pure object stepped with dt_s.

A manoeuvre produces a Track: position setpoint with velocity and acceleration feed-forward
(arena NED, m, m/s, m/s^2); the
heading is planned beside it (trajectory.YawPlanner) so that it stays continuous across
manoeuvres. A NaN component of a position setpoint means "that axis is not position-controlled"
(PX4's trajectory-setpoint convention): the estimator-failsafe landing uses it to descend on
velocity alone when the horizontal position can no longer be trusted.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from autopilot.guidance.params import GuidanceConfig
from autopilot.guidance.trajectory import LegLimits, StraightLeg
from autopilot.nav_state import NavState

# How far below home the landing setpoint may go: enough that the controller keeps pressing the
# skids onto the floor until touchdown is detected, not so far that its integrators wind up.
LAND_PUSH_BELOW_HOME_M = 0.3


class Track(NamedTuple):
    """One guidance output: where to be, how fast to move and accelerate there (NED, shape (3,))."""

    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    accel_ned_mps2: np.ndarray


def alt_above_home_m(pos_ned_m: np.ndarray, home_ned_m: np.ndarray) -> float:
    """Height above home, positive up (NED z is down)."""
    return float(-(pos_ned_m[2] - home_ned_m[2]))


def leg_limits(cfg: GuidanceConfig, cruise_mps: float | None = None) -> LegLimits:
    """The limits of an auto leg; cruise_mps overrides the configured cruise speed."""
    speed = cfg.cruise_mps if cruise_mps is None else cruise_mps
    return LegLimits(
        speed_xy_mps=min(speed, cfg.speed_max_mps),
        speed_up_mps=cfg.climb_mps,
        speed_down_mps=cfg.descend_mps,
        accel_mps2=min(cfg.accel_xy_mps2, cfg.accel_z_mps2),
        max_lead_m=cfg.max_lead_m,
    )


class Maneuver:
    """Base of all manoeuvres: step() gives the Track to follow; arrived() says it is done."""

    name = "maneuver"

    def step(self, dt_s: float, nav: NavState) -> Track:
        raise NotImplementedError

    def arrived(self, nav: NavState) -> bool:
        return False

    @property
    def target_ned_m(self) -> np.ndarray | None:
        """Where it is going in the end (separation: a neighbour there holds our place); None
        when it goes nowhere in particular."""
        return None


class Hold(Maneuver):
    """Hold a fixed point."""

    name = "hold"

    def __init__(self, pos_ned_m: np.ndarray) -> None:
        self.pos_ned_m = np.array(pos_ned_m, dtype=float)

    def step(self, dt_s: float, nav: NavState) -> Track:
        return Track(self.pos_ned_m.copy(), np.zeros(3), np.zeros(3))

    def arrived(self, nav: NavState) -> bool:
        return True

    @property
    def target_ned_m(self) -> np.ndarray | None:
        return self.pos_ned_m if np.all(np.isfinite(self.pos_ned_m)) else None


def braking_point(nav: NavState, accel_mps2: float) -> np.ndarray:
    """Where the vehicle stops if it brakes now at accel_mps2: the natural point to hold."""
    v = np.asarray(nav.vel_ned_mps, dtype=float)
    if not np.all(np.isfinite(v)):
        return np.array(nav.pos_ned_m, dtype=float)
    return np.asarray(nav.pos_ned_m, dtype=float) + v * np.linalg.norm(v) / (2.0 * accel_mps2)


class GoTo(Maneuver):
    """Fly one straight leg, then hold its end. Arrived when the carrot is on the end and the
    vehicle is within acceptance_m (3-D) of it."""

    name = "goto"

    def __init__(
        self, start_ned_m: np.ndarray, end_ned_m: np.ndarray, limits: LegLimits, acceptance_m: float
    ) -> None:
        self.leg = StraightLeg(start_ned_m, end_ned_m, limits)
        self.acceptance_m = acceptance_m

    @property
    def end_ned_m(self) -> np.ndarray:
        return self.leg.end_ned_m

    @property
    def target_ned_m(self) -> np.ndarray | None:
        return self.leg.end_ned_m

    def step(self, dt_s: float, nav: NavState) -> Track:
        pos, vel = self.leg.step(dt_s, nav.pos_ned_m)
        return Track(pos, vel, self.leg.accel_ned_mps2)

    def arrived(self, nav: NavState) -> bool:
        dist = float(np.linalg.norm(np.asarray(nav.pos_ned_m) - self.leg.end_ned_m))
        return self.leg.done and dist <= self.acceptance_m


class Land(Maneuver):
    """Descend over a fixed horizontal point (or on velocity alone when xy_ned_m is None), at
    descend_mps above land_slow_alt_m and land_mps below it, with limited vertical acceleration.
    Never 'arrives': touchdown is the land detector's decision."""

    name = "land"

    def __init__(
        self,
        start_ned_m: np.ndarray,
        xy_ned_m: np.ndarray | None,
        home_ned_m: np.ndarray,
        cfg: GuidanceConfig,
    ) -> None:
        self.xy_ned_m = None if xy_ned_m is None else np.array(xy_ned_m[:2], dtype=float)
        self.home_ned_m = np.array(home_ned_m, dtype=float)
        self.cfg = cfg
        self._z_m = float(start_ned_m[2])
        # Without a height (non-finite estimate) the descent runs on vertical speed alone and
        # never stops by itself: only a land detector with an estimate can say "on the floor".
        self._z_blind = not math.isfinite(self._z_m)
        self._vz_mps = 0.0

    @property
    def target_ned_m(self) -> np.ndarray | None:
        """The touchdown point (None on a blind descent)."""
        if self.xy_ned_m is None or self._z_blind:
            return None
        return np.array([*self.xy_ned_m, self.home_ned_m[2]])

    def step(self, dt_s: float, nav: NavState) -> Track:
        cfg = self.cfg
        if self._z_blind:
            vz_before = self._vz_mps
            self._vz_mps = min(cfg.land_mps, self._vz_mps + cfg.accel_z_mps2 * dt_s)
            az = (self._vz_mps - vz_before) / dt_s if dt_s > 0.0 else 0.0
            return Track(
                np.full(3, math.nan), np.array([0.0, 0.0, self._vz_mps]), np.array([0, 0, az])
            )
        alt = -(self._z_m - self.home_ned_m[2])
        target = cfg.land_mps if alt <= cfg.land_slow_alt_m else cfg.descend_mps
        # Slow down before the slow-landing height so the change of speed is smooth.
        above_slow = alt - cfg.land_slow_alt_m
        if above_slow > 0.0:
            target = min(
                target,
                math.sqrt(cfg.land_mps**2 + 2.0 * cfg.accel_z_mps2 * above_slow),
            )
        dv = cfg.accel_z_mps2 * dt_s
        vz_before = self._vz_mps
        self._vz_mps = min(target, self._vz_mps + dv) if target > self._vz_mps else target
        z_floor = self.home_ned_m[2] + LAND_PUSH_BELOW_HOME_M
        self._z_m = min(z_floor, self._z_m + self._vz_mps * dt_s)
        if self._z_m >= z_floor:
            self._vz_mps = 0.0
        az = (self._vz_mps - vz_before) / dt_s if dt_s > 0.0 else 0.0
        az = max(-cfg.accel_z_mps2, min(cfg.accel_z_mps2, az))
        xy = (math.nan, math.nan) if self.xy_ned_m is None else tuple(self.xy_ned_m)
        return Track(
            np.array([*xy, self._z_m]), np.array([0.0, 0.0, self._vz_mps]), np.array([0, 0, az])
        )


def takeoff(nav: NavState, home_ned_m: np.ndarray, alt_m: float, cfg: GuidanceConfig) -> GoTo:
    """Climb straight up from where the vehicle is to alt_m above home."""
    start = np.asarray(nav.pos_ned_m, dtype=float)
    end = np.array([start[0], start[1], home_ned_m[2] - alt_m])
    return GoTo(start, end, leg_limits(cfg), cfg.acceptance_m)


class Return(Maneuver):
    """Return to launch: climb to the return height if lower, fly home at that height, land.
    Closer to home than return_min_dist_m horizontally: land straight away."""

    name = "return"

    def __init__(
        self,
        start_ned_m: np.ndarray,
        home_ned_m: np.ndarray,
        cfg: GuidanceConfig,
        cruise_mps: float | None = None,
    ) -> None:
        self.home_ned_m = np.array(home_ned_m, dtype=float)
        self.cfg = cfg
        self.limits = leg_limits(cfg, cruise_mps)
        start = np.array(start_ned_m, dtype=float)
        horiz = float(np.linalg.norm(start[:2] - self.home_ned_m[:2]))
        self._legs: list[np.ndarray] = []
        if horiz >= cfg.return_min_dist_m:
            cruise_z = min(start[2], self.home_ned_m[2] - cfg.return_alt_m)
            if cruise_z < start[2] - 1e-6:
                self._legs.append(np.array([start[0], start[1], cruise_z]))
            self._legs.append(np.array([self.home_ned_m[0], self.home_ned_m[1], cruise_z]))
        self.phase = "climb"
        self._current: Maneuver = Hold(start)
        self._start_next(start)

    def _start_next(self, from_ned_m: np.ndarray) -> None:
        if self._legs:
            end = self._legs.pop(0)
            self.phase = "climb" if np.allclose(end[:2], from_ned_m[:2]) else "home"
            self._current = GoTo(from_ned_m, end, self.limits, self.cfg.acceptance_m)
        else:
            self.phase = "land"
            xy = self.home_ned_m if not isinstance(self._current, Hold) else from_ned_m
            self._current = Land(from_ned_m, xy, self.home_ned_m, self.cfg)

    def set_cruise(self, cruise_mps: float) -> None:
        self.limits = leg_limits(self.cfg, cruise_mps)
        if isinstance(self._current, GoTo):
            self._current.leg.set_limits(self.limits)

    @property
    def target_ned_m(self) -> np.ndarray | None:
        return self._current.target_ned_m

    def step(self, dt_s: float, nav: NavState) -> Track:
        if isinstance(self._current, GoTo) and self._current.arrived(nav):
            self._start_next(self._current.end_ned_m)
        return self._current.step(dt_s, nav)
