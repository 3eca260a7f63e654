"""What a flight mode is to the commander: its declared flags, the Mode protocol, and the context
through which it sees (and asks things of) the rest of the commander.

A mode is one class in one file under modes/, listed once in registry.py. The core makes one
instance of each per vehicle, so a mode may keep state of its own between enter() and exit().
Everything it needs of the commander comes through the ModeContext the core hands it: it never
reaches into the core. Times are t_us of the autopilot's clock, passed in with each call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from autopilot.commander_api import Event, FlockOffset, LandedState, ManualInput, Severity
from autopilot.guidance.flocking import FlockConfig
from autopilot.guidance.land_detector import LandDetector
from autopilot.guidance.maneuvers import Track
from autopilot.guidance.mission import MissionRunner
from autopilot.guidance.neighbor_belief import NeighborBelief
from autopilot.guidance.offboard import OffboardStream
from autopilot.guidance.params import GuidanceConfig
from autopilot.guidance.separation import SeparationConfig
from autopilot.guidance.trajectory import YawPlanner
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode

IDLE = Setpoint(idle=True)
_CENTRED_STICKS = (0.0, 0.0, 0.5, 0.0)  # pitch, roll, throttle, yaw


@dataclass(frozen=True, slots=True)
class ModeFlags:
    """What a mode declares about itself. The core, the failsafes and telemetry ask these, never
    a list of modes.

    armable: arming is allowed in it (after the prearm checks); disarming out of another mode
        falls back to HOLD.
    needs_position: it flies on the position estimate: the estimator and mocap failsafes watch
        it.
    needs_sticks: it is flown on the sticks alone: losing them is the manual failsafe (hold).
    needs_offboard: it is flown on the offboard stream: losing it is the offboard failsafe.
    automatic: it flies itself: pause/continue and CONDITION_YAW apply (and when a failsafe
        enters it without a position, the mode change says "(no position)").
    may_lift_off: it may take the vehicle off the ground: entering it forgets an earlier
        touchdown and restarts the no-takeoff disarm timer.
    safety_rank: how safe it is as a failsafe answer (HOLD 1 < RETURN 2 < LAND 3, 0 none): during
        a failsafe a user may pick it only if it is at least as safe as the failsafe's action.
    advanced, user_selectable: how a ground station offers it (AVAILABLE_MODES properties).
    """

    armable: bool = False
    needs_position: bool = False
    needs_sticks: bool = False
    needs_offboard: bool = False
    automatic: bool = False
    may_lift_off: bool = False
    safety_rank: int = 0
    advanced: bool = False
    user_selectable: bool = True


class ModeContext:
    """The commander as a mode sees it: one per commander, kept current by the core.

    Read: estimate (None before the first step; `nav` once there is one), armed, home_ned_m,
    params and guidance_cfg, mocap_loss_s and manual_loss_s (how old mocap and sticks may be),
    land (the land detector), touchdown_t_us, sticks, offboard (the setpoint stream), mission
    (the runner of the uploaded mission, None without one), cruise_mps (DO_CHANGE_SPEED, None:
    the configured cruise), setpoint (the last one sent).
    The flock: own_sysid (learnt from the relay's frames, 0 before any), neighbors (this step's
    beliefs about the other vehicles), neighbor_feed_age_s (since the last relay frame, inf
    before any), lost_frames (relay frames missed), flock_offset (the last accepted one),
    flock_goal_ned_m (where FLOCK's reference migrates, None: stay), separation_cfg, flock_cfg.
    Shared: yaw, the auto modes' heading planner (continuous across them; the core restarts it
    at every mode change). Ask: event(), switch_to() and the helpers below.
    """

    def __init__(
        self,
        params: Mapping[str, float],
        switch_to: Callable[[int, FlightMode], Mode],
        mocap_loss_s: float,
        manual_loss_s: float,
    ) -> None:
        self.params = params
        self.guidance_cfg = GuidanceConfig.from_params(params)
        self.mocap_loss_s = mocap_loss_s
        self.manual_loss_s = manual_loss_s
        self.estimate: NavState | None = None
        self.armed = False
        self.home_ned_m = np.zeros(3)
        self.land = LandDetector()
        self.touchdown_t_us: int | None = None
        self.sticks: ManualInput | None = None
        self.offboard = OffboardStream()
        self.mission: MissionRunner | None = None
        self.cruise_mps: float | None = None
        self.yaw = YawPlanner(0.0, self.guidance_cfg.yaw_rate_auto_radps)
        self.setpoint: Setpoint = IDLE
        self.own_sysid = 0
        self.neighbors: Sequence[NeighborBelief] = ()
        self.neighbor_feed_age_s = math.inf
        self.lost_frames = 0
        self.flock_offset: FlockOffset | None = None
        self.flock_goal_ned_m: np.ndarray | None = None
        self.separation_cfg = SeparationConfig.from_params(params)
        self.flock_cfg = FlockConfig.from_params(params)
        self.events: list[Event] = []
        self.reached: list[int] = []
        self._switch_to = switch_to

    @property
    def nav(self) -> NavState:
        """The latest estimate; modes run only once there is one."""
        if self.estimate is None:
            raise RuntimeError("no estimate yet")
        return self.estimate

    @property
    def landed(self) -> bool:
        return self.land.landed

    def event(self, t_us: int, severity: Severity, text: str) -> None:
        """Something a person should hear of (STATUSTEXT, flight log); 50 characters at most."""
        self.events.append(Event(int(t_us), severity, text[:50]))

    def switch_to(self, t_us: int, mode: FlightMode) -> Mode:
        """Leave the active mode for `mode` now (the core does what every mode change does);
        the mode then active."""
        return self._switch_to(t_us, mode)

    def position_ok(self) -> bool:
        """The estimate has a finite position and velocity to fly auto modes on."""
        nav = self.estimate
        return (
            nav is not None
            and bool(np.all(np.isfinite(nav.pos_ned_m)))
            and bool(np.all(np.isfinite(nav.vel_ned_mps)))
        )

    def position_problem(self) -> str:
        """Why a mode that needs a position may not be entered now ("" when it may)."""
        if not self.position_ok():
            return "no position estimate"
        if not self.nav.health.mocap_age_s <= self.mocap_loss_s:
            return "mocap stale"
        return ""

    def refused_without_position(self, mode: FlightMode) -> str:
        """The refusal of a mode that flies on the position when the armed vehicle has none
        ("" otherwise: disarmed, nothing flies yet)."""
        why = self.position_problem() if self.armed else ""
        return f"{mode.name} refused: {why}" if why else ""

    def refused_unless_armed(self, mode: FlightMode) -> str:
        """The refusal of a mode that only an armed vehicle flies ("" when armed)."""
        return "" if self.armed else f"{mode.name} refused: not armed"

    def manual_age_s(self, t_us: int) -> float:
        """Since the last stick input (inf: never)."""
        return math.inf if self.sticks is None else (t_us - self.sticks.t_us) * 1e-6

    def sticks_stale(self, t_us: int) -> bool:
        return self.manual_age_s(t_us) > self.manual_loss_s

    def sticks_or_centre(self, t_us: int) -> ManualInput:
        """The last sticks, or centred ones when none ever came."""
        return ManualInput(t_us, *_CENTRED_STICKS) if self.sticks is None else self.sticks

    def setpoint_pos(self) -> np.ndarray:
        """Where the last position setpoint was (continuity of new legs), else the vehicle."""
        sp = self.setpoint.pos_ned_m
        if sp is not None and np.all(np.isfinite(sp)) and not self.setpoint.idle:
            return np.array(sp, dtype=float)
        return np.array(self.nav.pos_ned_m, dtype=float)

    def track_setpoint(self, dt_s: float, track: Track) -> Setpoint:
        """An auto mode's setpoint: the track of its manoeuvre with the planned heading."""
        yaw, yaw_rate = self.yaw.step(dt_s)
        return Setpoint(
            pos_ned_m=track.pos_ned_m,
            vel_ned_mps=track.vel_ned_mps,
            accel_ned_mps2=track.accel_ned_mps2,
            yaw_rad=yaw,
            yaw_rate_radps=yaw_rate,
        )


class Mode(Protocol):
    """One flight mode. Subclass it (the hooks after step() have defaults) and list the class in
    registry.py. identity: its MAVLink identity; flags: what it declares."""

    identity: ClassVar[FlightMode]
    flags: ClassVar[ModeFlags]

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        """Why the user may not select this mode now ("" when they may): the full refusal text
        (STATUSTEXT, 50 characters). Failsafes that forbid it are the core's to check."""
        ...

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        """Start flying this mode from the present state. False: it cannot start without a
        position (only failsafes get here without one); the core lands blind instead."""
        ...

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        """The guidance step: this control cycle's setpoint (Setpoint(idle=True): motors idle)."""
        ...

    def exit(self, ctx: ModeContext) -> None:
        """Another mode takes over (or the vehicle disarmed): drop what enter() built."""
        return None

    def prearm_problem(self, ctx: ModeContext, t_us: int) -> str:
        """Why arming in this mode must wait ("" when it need not), beyond the common checks."""
        return ""

    def touchdown(self, ctx: ModeContext) -> None:
        """The land detector saw touchdown while this mode flew."""
        return None

    def speed_changed(self, ctx: ModeContext) -> None:
        """DO_CHANGE_SPEED set ctx.cruise_mps while this mode flew."""
        return None

    def landed_state(self, ctx: ModeContext) -> LandedState | None:
        """TAKEOFF while it climbs away from the ground, LANDING while it descends to touch
        down, None otherwise (the core reports on the ground or in the air)."""
        return None

    def target_ned_m(self, ctx: ModeContext) -> np.ndarray | None:
        """Where it is going in the end (a go-to's point, a waypoint, home), None when nowhere
        in particular: separation's deadlock rules ask it (guidance/separation.py)."""
        return None
