"""POSCTL: sticks to horizontal velocity in the heading frame and climb rate; centred sticks
brake and hold the position (without any sticks too). Only with a position when armed; entered
on the ground it idles until the throttle asks for a climb."""

from __future__ import annotations

from autopilot.commander.mode import IDLE, ModeContext, ModeFlags
from autopilot.commander.modes.sticks import StickMode
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class PosctlMode(StickMode):
    identity = FlightMode.POSCTL
    flags = ModeFlags(armable=True, needs_position=True, may_lift_off=True)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        return ctx.refused_without_position(self.identity)

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        sticks = ctx.sticks_or_centre(t_us)
        if self.waiting_on_ground(ctx, sticks):
            return IDLE
        return self.held.posctl(dt_s, ctx.nav, sticks, ctx.guidance_cfg)
