"""HOLD: hold the braking point where entered (on velocity alone without a position, which only
a failsafe asks). DO_REPOSITION and the geofence recovery fly a leg to their target and hold
there; a finished takeoff holds its end. Idle on the ground."""

from __future__ import annotations

import math

import numpy as np

from autopilot.commander.mode import IDLE, ModeContext, ModeFlags
from autopilot.commander.modes.maneuver import ManeuverMode
from autopilot.guidance.maneuvers import GoTo, Hold, braking_point
from autopilot.guidance.trajectory import LegLimits
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class HoldMode(ManeuverMode):
    identity = FlightMode.HOLD
    flags = ModeFlags(armable=True, needs_position=True, automatic=True, safety_rank=1)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        return ctx.refused_without_position(self.identity)

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        if ctx.position_ok():
            self.maneuver = Hold(braking_point(ctx.nav, ctx.guidance_cfg.accel_xy_mps2))
        else:
            self.maneuver = Hold(np.full(3, math.nan))  # NaN axes: not position-controlled
        return True

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        return IDLE if ctx.landed else self.follow(ctx, dt_s)

    def go_to(
        self, start_ned_m: np.ndarray, end_ned_m: np.ndarray, limits: LegLimits, acceptance_m: float
    ) -> None:
        """Fly a straight leg to end_ned_m, then hold it (entered already)."""
        self.maneuver = GoTo(start_ned_m, end_ned_m, limits, acceptance_m)

    def hold_at(self, pos_ned_m: np.ndarray) -> None:
        """Hold pos_ned_m rather than the braking point (entered already)."""
        self.maneuver = Hold(pos_ned_m)
