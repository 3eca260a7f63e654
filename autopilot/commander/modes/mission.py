"""MISSION: fly the uploaded mission (guidance/mission.py) from its current item; at the end hold,
or land (MIS_END_ACTION) unless the last item lands already. Only armed, only with a position.
The mission itself (items, current item, the runner) is the core's: the mission commands and
MISSION_CURRENT use it whatever the mode."""

from __future__ import annotations

from autopilot.commander.mode import IDLE, Mode, ModeContext, ModeFlags
from autopilot.commander_api import LandedState, Severity
from autopilot.guidance.mission import NAV_LAND, NAV_RETURN_TO_LAUNCH, MissionRunner
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode


class MissionMode(Mode):
    identity = FlightMode.MISSION
    flags = ModeFlags(needs_position=True, automatic=True, may_lift_off=True)

    def __init__(self) -> None:
        self._end_done = False  # "Mission complete" said (and the end action taken)

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        if why := ctx.refused_without_position(self.identity):
            return why
        if ctx.mission is None:
            return "Mission refused: no mission"
        return "" if ctx.armed else "Mission refused: not armed"

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        if not ctx.position_ok():
            return False
        runner = _runner(ctx)
        seq = runner.current_seq
        seq = seq if 0 <= seq < runner.count else 0  # finished: from the start
        runner.start(seq, ctx.nav, ctx.setpoint_pos(), ctx.home_ned_m, ctx.guidance_cfg, ctx.landed)
        if ctx.cruise_mps is not None and runner.cruise_mps is None:
            runner.set_cruise(ctx.cruise_mps)
        self._end_done = False
        return True

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        runner = _runner(ctx)
        landed_done = runner.finished and ctx.landed
        track = None if landed_done else runner.step(dt_s, ctx.nav)
        ctx.reached.extend(runner.take_reached())
        if runner.yaw_target_rad is not None:
            ctx.yaw.set_target(runner.yaw_target_rad)
            runner.yaw_target_rad = None
        landing: Mode | None = None
        if runner.finished and not self._end_done:
            self._end_done = True
            last = runner.items[-1].command if runner.items else 0
            if ctx.guidance_cfg.end_action_land and last not in (NAV_RETURN_TO_LAUNCH, NAV_LAND):
                ctx.event(t_us, Severity.INFO, "Mission complete, landing")
                landing = ctx.switch_to(t_us, FlightMode.LAND)
            else:
                ctx.event(t_us, Severity.INFO, "Mission complete")
        if track is None:
            return IDLE
        if landing is not None:
            return landing.step(ctx, t_us, 0.0)  # this cycle already flies the landing
        return ctx.track_setpoint(dt_s, track)

    def touchdown(self, ctx: ModeContext) -> None:
        runner = _runner(ctx)
        runner.notify_landed()  # completes a landing item
        ctx.reached.extend(runner.take_reached())

    def landed_state(self, ctx: ModeContext) -> LandedState | None:
        return LandedState.LANDING if ctx.mission is not None and ctx.mission.landing else None


def _runner(ctx: ModeContext) -> MissionRunner:
    assert ctx.mission is not None, "MISSION is flown only with a mission"
    return ctx.mission
