"""What the modes that fly one guidance manoeuvre share (HOLD, TAKEOFF, LAND, RETURN): the
manoeuvre, its setpoint with the planned heading, and a DO_CHANGE_SPEED applied to it."""

from __future__ import annotations

from autopilot.commander.mode import Mode, ModeContext
from autopilot.guidance.maneuvers import GoTo, Maneuver, Return, leg_limits
from autopilot.setpoint import Setpoint


class ManeuverMode(Mode):
    """Base of a mode flying `maneuver` (built by enter(), dropped by exit())."""

    def __init__(self) -> None:
        self.maneuver: Maneuver | None = None

    def exit(self, ctx: ModeContext) -> None:
        self.maneuver = None

    def follow(self, ctx: ModeContext, dt_s: float) -> Setpoint:
        """The manoeuvre's next track as the setpoint."""
        assert self.maneuver is not None, "entered modes have a manoeuvre"
        return ctx.track_setpoint(dt_s, self.maneuver.step(dt_s, ctx.nav))

    def speed_changed(self, ctx: ModeContext) -> None:
        if ctx.cruise_mps is None:
            return
        if isinstance(self.maneuver, GoTo):
            self.maneuver.leg.set_limits(leg_limits(ctx.guidance_cfg, ctx.cruise_mps))
        elif isinstance(self.maneuver, Return):
            self.maneuver.set_cruise(ctx.cruise_mps)
