"""RETURN: climb to RTL_RETURN_ALT if lower, fly home at that height, land there (closer than
RTL_MIN_DIST: land straight away). Only armed, and only with a position."""

from __future__ import annotations

from autopilot.commander.mode import IDLE, ModeContext, ModeFlags
from autopilot.commander.modes.maneuver import ManeuverMode
from autopilot.commander_api import LandedState
from autopilot.guidance.maneuvers import Return
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class ReturnMode(ManeuverMode):
    identity = FlightMode.RETURN
    flags = ModeFlags(needs_position=True, automatic=True, safety_rank=2)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        why = ctx.refused_without_position(self.identity)
        return why or ctx.refused_unless_armed(self.identity)

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        if not ctx.position_ok():
            return False
        nav = ctx.nav
        self.maneuver = Return(nav.pos_ned_m, ctx.home_ned_m, ctx.guidance_cfg, ctx.cruise_mps)
        if ctx.landed:
            ctx.touchdown_t_us = t_us  # already down: the disarm delay runs from now
        return True

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        return IDLE if ctx.landed else self.follow(ctx, dt_s)

    def landed_state(self, ctx: ModeContext) -> LandedState | None:
        landing = isinstance(self.maneuver, Return) and self.maneuver.phase == "land"
        return LandedState.LANDING if landing else None
