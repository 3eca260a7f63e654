"""TAKEOFF: climb straight up at MPC_Z_VEL_UP to the height above home (MIS_TAKEOFF_ALT, or the
command's), then HOLD there. Only armed, and only with a position."""

from __future__ import annotations

from autopilot.commander.mode import IDLE, ModeContext, ModeFlags
from autopilot.commander.modes.hold import HoldMode
from autopilot.commander.modes.maneuver import ManeuverMode
from autopilot.commander_api import LandedState, Severity
from autopilot.guidance.maneuvers import GoTo, takeoff
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class TakeoffMode(ManeuverMode):
    identity = FlightMode.TAKEOFF
    flags = ModeFlags(needs_position=True, automatic=True, may_lift_off=True)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        why = ctx.refused_without_position(self.identity)
        return why or ctx.refused_unless_armed(self.identity)

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        if not ctx.position_ok():
            return False
        self.climb_to(ctx, ctx.guidance_cfg.takeoff_alt_m)
        return True

    def climb_to(self, ctx: ModeContext, alt_m: float) -> None:
        """Climb to alt_m above home instead (MAV_CMD_NAV_TAKEOFF's altitude; entered already)."""
        self.maneuver = takeoff(ctx.nav, ctx.home_ned_m, alt_m, ctx.guidance_cfg)

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        if ctx.landed and ctx.touchdown_t_us is not None:
            return IDLE
        climb = self.maneuver
        assert isinstance(climb, GoTo)
        track = climb.step(dt_s, ctx.nav)
        if climb.arrived(ctx.nav):
            ctx.event(t_us, Severity.INFO, "Takeoff complete")
            hold = ctx.switch_to(t_us, FlightMode.HOLD)
            assert isinstance(hold, HoldMode)
            hold.hold_at(climb.end_ned_m)
        return ctx.track_setpoint(dt_s, track)

    def landed_state(self, ctx: ModeContext) -> LandedState | None:
        return LandedState.TAKEOFF
