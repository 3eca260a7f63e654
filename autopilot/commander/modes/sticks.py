"""What the four stick-driven modes share (MANUAL, STABILIZED, ALTCTL, POSCTL): the held heading,
altitude and position of guidance.manual.StickModes, restarted at entry; the ground hold of the
modes that hold a height; and their stick checks. Stick conventions: guidance/manual.py."""

from __future__ import annotations

from autopilot.commander.mode import Mode, ModeContext
from autopilot.commander_api import ManualInput
from autopilot.guidance.manual import StickModes, centred_throttle

THROTTLE_LOW = 0.1  # arming with the collective above this could jump


class StickMode(Mode):
    """Base of a stick-driven mode; `held` keeps what the sticks do not command."""

    def __init__(self) -> None:
        self.held = StickModes()
        self._ground_hold = True

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        self.held.reset(ctx.nav)
        self._ground_hold = ctx.landed
        return True

    def waiting_on_ground(self, ctx: ModeContext, sticks: ManualInput) -> bool:
        """Entered on the ground, a height-holding mode idles until the throttle asks for a
        climb, then flies from where it is."""
        if not self._ground_hold:
            return False
        if centred_throttle(sticks.throttle, ctx.guidance_cfg.stick_deadzone) <= 0.0:
            return True
        self._ground_hold = False
        self.held.reset(ctx.nav)
        return False

    def refused_without_sticks(self, ctx: ModeContext, t_us: int) -> str:
        """The refusal of a mode flown on the sticks alone when the armed vehicle has none."""
        if ctx.armed and ctx.sticks_stale(t_us):
            return f"{self.identity.name} refused: no manual input"
        return ""

    def sticks_prearm_problem(self, ctx: ModeContext, t_us: int, throttle_low: bool) -> str:
        """Arming on the sticks needs them fresh (and, throttle_low, the collective down)."""
        if ctx.sticks_stale(t_us):
            return "PREARM: no manual input"
        if throttle_low and ctx.sticks is not None and ctx.sticks.throttle > THROTTLE_LOW:
            return "PREARM: throttle not low"
        return ""
