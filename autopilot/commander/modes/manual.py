"""MANUAL: sticks to roll/pitch angle and collective, the yaw stick to yaw rate (the gyro yaw
stabilisation of the paper's data-collection flights; no heading hold)."""

from __future__ import annotations

from autopilot.commander.mode import ModeContext, ModeFlags
from autopilot.commander.modes.sticks import StickMode
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class ManualMode(StickMode):
    identity = FlightMode.MANUAL
    flags = ModeFlags(armable=True, needs_sticks=True, may_lift_off=True, advanced=True)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        return self.refused_without_sticks(ctx, t_us)

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        return self.held.manual(ctx.sticks_or_centre(t_us), ctx.guidance_cfg)

    def prearm_problem(self, ctx: ModeContext, t_us: int) -> str:
        return self.sticks_prearm_problem(ctx, t_us, throttle_low=True)
