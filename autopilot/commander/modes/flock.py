"""FLOCK: the flocking rules (guidance/flocking.py) on the neighbour table, flown as a velocity
setpoint by whatever velocity controller flies.

Entry: armed, airborne, a good position estimate and fresh neighbour data (the relay's frames
arriving). It flies the rules' command with the heading of the yaw policy (rate-limited by the
auto modes' heading planner). When the neighbour feed goes stale, or the leader is not heard, it
holds where it brakes to, at its own altitude layer, and says so; when the data returns it flocks
again. The commanded offset (MAV_CMD_US_FLOCK_OFFSET, none: free flocking) takes effect at once;
a DO_REPOSITION moves the flock's goal (the core keeps it in ctx.flock_goal_ned_m; each entry
starts without one). The hard keep-out is not this mode's: the core's separation shapes its
setpoint as it shapes every mode's.
"""

from __future__ import annotations

import numpy as np

from autopilot.commander.mode import IDLE, Mode, ModeContext, ModeFlags
from autopilot.commander_api import Severity
from autopilot.guidance.flocking import FLOCKING, FlockOutput, FlockRules
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class FlockMode(Mode):
    identity = FlightMode.FLOCK
    flags = ModeFlags(needs_position=True, automatic=True)

    def __init__(self) -> None:
        self.rules: FlockRules | None = None
        self.output: FlockOutput | None = None  # the last step's, for US_FLOCK_STATUS
        self.lost_at_entry = 0  # relay frames lost before this entry
        self._state = FLOCKING

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        if why := ctx.refused_unless_armed(self.identity):
            return why
        if ctx.landed:
            return "FLOCK refused: on the ground"
        if why := ctx.refused_without_position(self.identity):
            return why
        if not ctx.neighbor_feed_age_s <= ctx.separation_cfg.stale_s:
            return "FLOCK refused: no fresh neighbour data"
        return ""

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        if not ctx.position_ok():
            return False
        nav = ctx.nav
        self.rules = FlockRules(ctx.own_sysid, nav.yaw_rad)
        self.rules.reset(nav.vel_ned_mps, nav.yaw_rad)
        self.output = None
        self.lost_at_entry = ctx.lost_frames
        self._state = FLOCKING
        ctx.flock_goal_ned_m = None
        return True

    def exit(self, ctx: ModeContext) -> None:
        self.rules = None
        self.output = None

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        if ctx.landed or self.rules is None:
            return IDLE
        nav = ctx.nav
        fresh = ctx.neighbor_feed_age_s <= ctx.separation_cfg.stale_s
        out = self.rules.step(
            dt_s,
            nav.pos_ned_m,
            nav.vel_ned_mps,
            ctx.neighbors,
            fresh,
            ctx.flock_offset,
            ctx.flock_goal_ned_m,
            ctx.flock_cfg,
        )
        self.output = out
        if out.state != self._state:
            self._state = out.state
            severity = Severity.INFO if out.state == FLOCKING else Severity.WARNING
            ctx.event(t_us, severity, f"Flock: {out.state}")
        ctx.yaw.set_target(out.yaw_rad)
        yaw, yaw_rate = ctx.yaw.step(dt_s)
        if out.hold_ned_m is not None:
            return Setpoint(
                pos_ned_m=out.hold_ned_m,
                vel_ned_mps=np.zeros(3),
                yaw_rad=yaw,
                yaw_rate_radps=yaw_rate,
            )
        return Setpoint(vel_ned_mps=out.vel_ned_mps, yaw_rad=yaw, yaw_rate_radps=yaw_rate)
