"""STABILIZED: as MANUAL, with the heading held while the yaw stick is centred."""

from __future__ import annotations

from autopilot.commander.mode import ModeContext, ModeFlags
from autopilot.commander.modes.sticks import StickMode
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class StabilizedMode(StickMode):
    identity = FlightMode.STABILIZED
    flags = ModeFlags(armable=True, needs_sticks=True, may_lift_off=True)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        return self.refused_without_sticks(ctx, t_us)

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        sticks = ctx.sticks_or_centre(t_us)
        return self.held.stabilized(dt_s, ctx.nav, sticks, ctx.guidance_cfg)

    def prearm_problem(self, ctx: ModeContext, t_us: int) -> str:
        return self.sticks_prearm_problem(ctx, t_us, throttle_low=True)
