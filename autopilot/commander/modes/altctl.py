"""ALTCTL: sticks to roll/pitch angle, the throttle to climb rate about a held altitude (0.5 is
the centre). Entered on the ground it idles until the throttle asks for a climb."""

from __future__ import annotations

from autopilot.commander.mode import IDLE, ModeContext, ModeFlags
from autopilot.commander.modes.sticks import StickMode
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class AltctlMode(StickMode):
    identity = FlightMode.ALTCTL
    flags = ModeFlags(armable=True, may_lift_off=True)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        return ""

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        sticks = ctx.sticks_or_centre(t_us)
        if self.waiting_on_ground(ctx, sticks):
            return IDLE
        return self.held.altctl(dt_s, ctx.nav, sticks, ctx.guidance_cfg)

    def prearm_problem(self, ctx: ModeContext, t_us: int) -> str:
        # A centred throttle holds the height: no need for it to be low.
        return self.sticks_prearm_problem(ctx, t_us, throttle_low=False)
