"""OFFBOARD: fly the offboard setpoint stream (SET_POSITION_TARGET_*), the heading held where
entered when the stream gives none. Entered only armed and while the stream is fresh
(COM_OF_RATE_MIN, as PX4); losing it is the offboard failsafe (autopilot/failsafe.py)."""

from __future__ import annotations

from autopilot.commander.mode import Mode, ModeContext, ModeFlags
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class OffboardMode(Mode):
    identity = FlightMode.OFFBOARD
    # Not for a menu: it needs a setpoint stream running first.
    flags = ModeFlags(
        needs_position=True, needs_offboard=True, may_lift_off=True, user_selectable=False
    )

    def __init__(self) -> None:
        self._yaw_rad = 0.0  # the heading when entered

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        if why := ctx.refused_without_position(self.identity):
            return why
        if not ctx.offboard.fresh_for_entry(t_us, ctx.params["COM_OF_RATE_MIN"]):
            return "OFFBOARD refused: no setpoint stream"
        return ctx.refused_unless_armed(self.identity)

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        self._yaw_rad = ctx.nav.yaw_rad
        return True

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        sp = ctx.offboard.latest
        assert sp is not None  # entry requires a fresh stream
        if sp.yaw_rad is not None or sp.yaw_rate_radps is not None:
            return sp
        return Setpoint(
            pos_ned_m=sp.pos_ned_m,
            vel_ned_mps=sp.vel_ned_mps,
            accel_ned_mps2=sp.accel_ned_mps2,
            yaw_rad=self._yaw_rad,
            roll_rad=sp.roll_rad,
            pitch_rad=sp.pitch_rad,
            thrust_frac=sp.thrust_frac,
            idle=sp.idle,
        )
