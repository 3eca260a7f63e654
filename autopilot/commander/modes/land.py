"""LAND: descend over the braking point (MPC_Z_VEL_DN, then MPC_LAND_SPEED below MPC_LAND_ALT);
touchdown is the land detector's, and the core disarms COM_DISARM_LAND later. Without a position
(the estimator failsafe, or any failsafe that finds none) it descends on velocity alone. Landing
is the last resort: it is never refused for want of a position."""

from __future__ import annotations

from autopilot.commander.mode import IDLE, ModeContext, ModeFlags
from autopilot.commander.modes.maneuver import ManeuverMode
from autopilot.commander_api import LandedState
from autopilot.guidance.maneuvers import Land, braking_point
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class LandMode(ManeuverMode):
    identity = FlightMode.LAND
    flags = ModeFlags(needs_position=True, automatic=True, safety_rank=3)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        return ctx.refused_unless_armed(self.identity)

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        if not ctx.position_ok():
            self.descend_blind(ctx)
            return True
        nav = ctx.nav
        xy = braking_point(nav, ctx.guidance_cfg.accel_xy_mps2)
        self.maneuver = Land(nav.pos_ned_m, xy, ctx.home_ned_m, ctx.guidance_cfg)
        if ctx.landed:
            ctx.touchdown_t_us = t_us  # already down: the disarm delay runs from now
        return True

    def descend_blind(self, ctx: ModeContext) -> None:
        """Descend on velocity alone from here (entered already): the horizontal position can no
        longer be trusted."""
        self.maneuver = Land(ctx.nav.pos_ned_m, None, ctx.home_ned_m, ctx.guidance_cfg)

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        return IDLE if ctx.landed else self.follow(ctx, dt_s)

    def landed_state(self, ctx: ModeContext) -> LandedState | None:
        return LandedState.LANDING
