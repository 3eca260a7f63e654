"""The commander's core: arming and prearm, failsafe application, input freshness, touchdown and
auto-disarm, the commands, and the active flight mode, whose setpoint leaves through step().

Implements autopilot.commander_api.CommanderApi. Pure: every call carries t_us of the autopilot's
clock (step() takes it from nav.t_us unless given); no clocks, sockets, threads or prints. The
MAVLink endpoint turns these results into COMMAND_ACK / STATUSTEXT; the runtime loop calls step()
once per control cycle and hands the setpoint to the controller.

Arena NED, SI units; altitude above home = -(z - home_z). Home defaults to where the vehicle
arms. What each mode does is its file under modes/ (registry.py lists them); conventions of the
setpoints: guidance/maneuvers.py (NaN components of pos/vel mean "axis not controlled") and
guidance/manual.py (stick modes). Arming only in armable modes, after the prearm checks
(autopilot/prearm.py); failsafes and their precedence: autopilot/failsafe.py, docs/failsafes.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import TypeVar

import numpy as np

from autopilot.commander.mode import IDLE, Mode, ModeContext
from autopilot.commander.modes.flock import FlockMode
from autopilot.commander.modes.hold import HoldMode
from autopilot.commander.modes.land import LandMode
from autopilot.commander.modes.sticks import StickMode
from autopilot.commander.modes.takeoff import TakeoffMode
from autopilot.commander.params import CommanderParams
from autopilot.commander.registry import MODES, ModeRegistry
from autopilot.commander_api import (
    ACCEPTED,
    RESULT_DENIED,
    RESULT_TEMPORARILY_REJECTED,
    CommanderStatus,
    CommandResult,
    Event,
    FlockOffset,
    FlockReference,
    LandedState,
    ManualInput,
    MissionItem,
    RebootRequest,
    Severity,
)
from autopilot.failsafe import (
    NAV_STALE_S,
    ActiveFailsafe,
    FailsafeAction,
    FailsafeConfig,
    FailsafeInputs,
    FailsafeMonitor,
    fence_breach,
    fence_of,
)
from autopilot.guidance.flock_offset import flock_offset_problem, normalised
from autopilot.guidance.flocking import FlockConfig
from autopilot.guidance.maneuvers import alt_above_home_m, leg_limits
from autopilot.guidance.manual import check_sticks
from autopilot.guidance.mission import MissionRunner, validate_mission
from autopilot.guidance.neighbor_belief import predict
from autopilot.guidance.neighbors import NeighborFrame, NeighborTable
from autopilot.guidance.params import GuidanceConfig
from autopilot.guidance.separation import (
    SeparationConfig,
    SeparationFilter,
    overrides_pilot,
    stale_obstruction,
)
from autopilot.guidance.trajectory import YawPlanner
from autopilot.nav_state import NavState
from autopilot.prearm import prearm_failures
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode

# The failsafe actions on the modes' safety_rank scale (ModeFlags): a mode at least this safe
# answers the failsafe.
_ACTION_RANK = {
    FailsafeAction.HOLD: 1,
    FailsafeAction.RETURN: 2,
    FailsafeAction.LAND: 3,
    FailsafeAction.LAND_BLIND: 3,
    FailsafeAction.TERMINATE: 4,
}


_M = TypeVar("_M", bound=Mode)


def _denied(text: str) -> CommandResult:
    return CommandResult(RESULT_DENIED, text[:50])


class Commander:
    """Modes, failsafes and arming of one vehicle (implements CommanderApi). modes: the flight
    modes it flies (registry.MODES; it needs HOLD, LAND, RETURN, TAKEOFF and MISSION)."""

    def __init__(self, params: Mapping[str, float], modes: ModeRegistry = MODES) -> None:
        self._p = CommanderParams(params)
        self._cfg_rev: int | None = None
        self._fcfg = fcfg = FailsafeConfig.from_params(self._p)
        self._ctx = ModeContext(self._p, self._enter_mode, fcfg.mocap_loss_s, fcfg.manual_loss_s)
        self._modes = modes.instances()
        for needed in (FlightMode.RETURN, FlightMode.MISSION):
            if needed not in self._modes:
                raise ValueError(f"a commander needs a {needed.name} mode")
        self._hold = self._typed(FlightMode.HOLD, HoldMode)
        self._landing = self._typed(FlightMode.LAND, LandMode)
        self._takeoff = self._typed(FlightMode.TAKEOFF, TakeoffMode)
        flock = self._modes.get(FlightMode.FLOCK)
        self._flock = flock if isinstance(flock, FlockMode) else None
        self._active: Mode = self._hold
        # Known once: isinstance against a Protocol's subclass is slow (typing's metaclass check)
        self._stick_modes = tuple(m for m in self._modes.values() if isinstance(m, StickMode))

        self._terminated = False
        self._home_explicit = False
        self._t_us: int | None = None  # of the last step
        self._battery_v = math.nan
        self._nav_age_s = 0.0
        self._ground_since_t_us = 0  # armed (or last asked to lift off) at

        self._fs = FailsafeMonitor(modes)
        self._fs_applied: tuple[str, FailsafeAction] | None = None
        self._fs_shown = ""  # failsafe name kept on display until the user picks a mode
        self._fs_active: list[ActiveFailsafe] = []
        self._fs_seen: set[str] = set()

        self._gcs_last_t_us: int | None = None
        self._paused_mode: FlightMode | None = None
        self._mission_items: list[MissionItem] = []
        self._neighbors = NeighborTable()
        self._neighbor_frame_t_us: int | None = None  # vehicle clock when the last frame came
        self._separation = SeparationFilter(0)
        self._reboot = RebootRequest.NONE
        self._prearm: tuple[str, ...] = ("PREARM: no estimate",)
        self._offboard_clamped = False  # the last OFFBOARD position was beyond the fence

    def _typed(self, mode: FlightMode, kind: type[_M]) -> _M:
        impl = self._modes.get(mode)
        if not isinstance(impl, kind):
            raise ValueError(f"a commander needs {kind.__name__} as its {mode.name} mode")
        return impl

    # ------------------------------------------------------------------ helpers
    def _configs(self) -> None:
        rev = self._p.revision
        if rev is None or rev != self._cfg_rev:
            ctx = self._ctx
            ctx.guidance_cfg = GuidanceConfig.from_params(self._p)
            self._fcfg = FailsafeConfig.from_params(self._p)
            ctx.mocap_loss_s, ctx.manual_loss_s = self._fcfg.mocap_loss_s, self._fcfg.manual_loss_s
            ctx.separation_cfg = SeparationConfig.from_params(self._p)
            ctx.flock_cfg = FlockConfig.from_params(self._p)
            ctx.yaw.rate_radps = ctx.guidance_cfg.yaw_rate_auto_radps
            self._cfg_rev = rev

    def _now(self, t_us: int) -> int:
        return int(t_us) if self._t_us is None else max(int(t_us), self._t_us)

    def _gcs_link_back(self) -> bool:
        if self._gcs_last_t_us is None or self._t_us is None:
            return False
        return (self._t_us - self._gcs_last_t_us) * 1e-6 <= self._fcfg.link_loss_s

    def _failsafe_blocks(self, mode: FlightMode) -> str | None:
        """Why a failsafe in effect refuses the user's mode, or None."""
        for fs in self._fs_active:
            if fs.name == "gcs_link" and self._gcs_link_back():
                continue  # a heartbeat came in since the last step: the link is back
            need = _ACTION_RANK[fs.action]
            rank = self._modes[mode].flags.safety_rank
            if fs.name == "geofence" and mode is FlightMode.HOLD:
                rank = 0  # holding outside the fence is no recovery
            if rank < need:
                return f"{mode.name} refused: failsafe {fs.name}"
        return None

    # ------------------------------------------------------------------ mode entry (no checks)
    def _enter_mode(self, t_us: int, mode: FlightMode) -> Mode:
        """Leave the active mode for `mode` (what every mode change does); the mode then active:
        LAND when `mode` cannot start without a position."""
        ctx = self._ctx
        nav = ctx.nav
        new = self._modes[mode]
        changed = new is not self._active
        self._active.exit(ctx)
        self._separation.reset()
        if mode is not FlightMode.HOLD:
            self._paused_mode = None
        if new.flags.may_lift_off:
            # Forget an earlier touchdown and restart the no-takeoff disarm timer, or the vehicle
            # could disarm while it is still spooling up.
            ctx.touchdown_t_us = None
            self._ground_since_t_us = t_us
        yaw_now = ctx.setpoint.yaw_rad if ctx.setpoint.yaw_rad is not None else nav.yaw_rad
        ctx.yaw = YawPlanner(
            yaw_now if math.isfinite(yaw_now) else 0.0, ctx.guidance_cfg.yaw_rate_auto_radps
        )
        self._active = new
        if not new.enter(ctx, t_us):
            # Only failsafes get here without a position (commands are refused first): descend
            # on velocity alone.
            new = self._active = self._landing
            new.enter(ctx, t_us)
        if changed:
            blind = new.flags.automatic and not ctx.position_ok()
            suffix = " (no position)" if blind else ""
            ctx.event(t_us, Severity.INFO, f"Mode {new.identity.name}{suffix}")
        return new

    # ------------------------------------------------------------------ the control step
    def step(self, nav: NavState, battery_voltage_v: float, t_us: int | None = None) -> Setpoint:
        """CommanderApi.step. t_us (optional, an extension): the loop's clock (the HAL frame's
        time). Given, the commander's timers run on it and an estimate that stops advancing
        (no IMU samples) is seen as stale; without it the clock is nav.t_us."""
        ctx = self._ctx
        nav_t_us = int(nav.t_us)
        t_us = nav_t_us if t_us is None else int(t_us)
        if self._t_us is not None and t_us < self._t_us:
            raise ValueError(f"step at t_us {t_us} is before the last step ({self._t_us})")
        pos = np.asarray(nav.pos_ned_m, dtype=float)
        if pos.shape != (3,) or np.asarray(nav.q_ned_frd).shape != (4,):
            raise ValueError("nav.pos_ned_m must have shape (3,) and nav.q_ned_frd shape (4,)")
        self._nav_age_s = max(t_us - nav_t_us, 0) * 1e-6
        dt_s = 0.0 if self._t_us is None else (t_us - self._t_us) * 1e-6
        self._t_us = t_us
        ctx.estimate = nav
        self._battery_v = float(battery_voltage_v)
        self._configs()

        if ctx.armed and ctx.land.update(dt_s, nav, ctx.home_ned_m, self._p):
            ctx.touchdown_t_us = t_us
            ctx.event(t_us, Severity.INFO, "Touchdown")
            self._active.touchdown(ctx)

        self._update_neighbors(t_us)
        self._run_failsafes(t_us, nav)

        flying = ctx.armed and not self._terminated
        setpoint = self._active.step(ctx, t_us, dt_s) if flying else IDLE
        self._auto_disarm(t_us)
        if not ctx.armed:
            setpoint = IDLE
        # Every mode's setpoint leaves the commander here, and only here, whatever the mode
        # asked: shaped so that no neighbour comes closer than the keep-out, then cut so that the
        # vehicle stops before the arena's wall (the fence has the last word: a sidestep must not
        # carry a vehicle through the net).
        setpoint = self._fenced(self._separated(t_us, dt_s, setpoint), nav)
        ctx.setpoint = setpoint
        self._prearm = self._prearm_checks()
        return setpoint

    def _update_neighbors(self, t_us: int) -> None:
        """This step's beliefs about the other vehicles (guidance/neighbor_belief.py)."""
        ctx = self._ctx
        cfg = ctx.separation_cfg
        self._neighbors.prune(t_us, cfg.forget_s)
        ctx.neighbors = predict(self._neighbors.fresh_stacked(t_us, cfg.forget_s), t_us, cfg.belief)
        last = self._neighbor_frame_t_us
        ctx.neighbor_feed_age_s = math.inf if last is None else max(t_us - last, 0) * 1e-6
        ctx.lost_frames = self._neighbors.lost_frames

    def _separated(self, t_us: int, dt_s: float, setpoint: Setpoint) -> Setpoint:
        """The separation core's shaping of the active mode's setpoint (guidance/separation.py);
        its events join the commander's."""
        ctx = self._ctx
        nav = ctx.estimate
        if nav is None:
            return setpoint
        cfg = ctx.separation_cfg
        pilot: bool | None = None
        if self._active in self._stick_modes:
            # MANUAL and STABILIZED fly attitude on the sticks alone; POSCTL, ALTCTL assist.
            pilot = overrides_pilot(cfg.stick_policy, self._active.flags.needs_sticks)
        shaped = self._separation.shape(
            t_us,
            dt_s,
            nav.pos_ned_m,
            nav.vel_ned_mps,
            setpoint,
            ctx.neighbors,
            cfg,
            pilot,
            self._active.target_ned_m(ctx),
        )
        ctx.events.extend(self._separation.take_events())
        return shaped

    def _stale_refusal(self, what: str, target_ned_m: np.ndarray) -> CommandResult | None:
        """A move refused because it heads towards a neighbour whose data is stale."""
        ctx = self._ctx
        here = np.asarray(ctx.nav.pos_ned_m, dtype=float)
        target = np.asarray(target_ned_m, dtype=float)
        if not np.all(np.isfinite(target)):
            return None  # nowhere in particular ("here" items): no move to judge
        nb = stale_obstruction(here, target, ctx.neighbors, ctx.separation_cfg)
        if nb is None:
            return None
        return _denied(f"{what} refused: {nb.sysid} stale {nb.age_s:.1f} s")

    def _fenced(self, sp: Setpoint, nav: NavState) -> Setpoint:
        """A velocity toward the arena wall is cut so the vehicle can stop before the breach
        line (guidance/fence.py), whichever mode asked for it."""
        if sp.vel_ned_mps is None or sp.idle:
            return sp
        gcfg = self._ctx.guidance_cfg
        vel = fence_of(self._fcfg).limit_velocity(
            nav.pos_ned_m, sp.vel_ned_mps, gcfg.accel_xy_mps2, gcfg.accel_z_mps2
        )
        if np.array_equal(vel, sp.vel_ned_mps, equal_nan=True):
            return sp
        return replace(sp, vel_ned_mps=vel)

    def _run_failsafes(self, t_us: int, nav: NavState) -> None:
        ctx = self._ctx
        inputs = FailsafeInputs(
            t_us=t_us,
            armed=ctx.armed,
            mode=self._active.identity,
            nav=nav,
            battery_voltage_v=self._battery_v,
            gcs_last_t_us=self._gcs_last_t_us,
            offboard_age_s=ctx.offboard.age_s(t_us),
            manual_age_s=ctx.manual_age_s(t_us),
            terminate_requested=self._terminated,
            nav_age_s=self._nav_age_s,
        )
        active = self._fs.update(inputs, self._fcfg)
        self._fs_active = active
        names = {a.name for a in active}
        top = active[0] if active else None
        for fs in active[1:]:
            if fs.name not in self._fs_seen and top is not None:
                ctx.event(t_us, Severity.WARNING, f"{fs.name} failsafe under {top.name}")
        self._fs_seen = names
        if top is None:
            self._fs_applied = None
            return
        if self._fs_applied == (top.name, top.action):
            return
        self._fs_applied = (top.name, top.action)
        self._fs_shown = top.name
        if self._already_safer(top):
            cause = top.text.split(",")[0]  # "Failsafe: GCS link lost"
            ctx.event(t_us, top.severity, f"{cause}, continuing {self._active.identity.name}")
            return
        ctx.event(t_us, top.severity, top.text)
        self._apply_action(t_us, top)

    def _already_safer(self, fs: ActiveFailsafe) -> bool:
        """The vehicle already does something at least as safe as the failsafe asks (e.g. a
        low-battery return while landing): keep doing it. Termination, the blind landing, the
        fence recovery (it has a place to go) and the mocap hold (stop moving on dead reckoning)
        always act."""
        if fs.action in (FailsafeAction.TERMINATE, FailsafeAction.LAND_BLIND):
            return False
        if fs.target_ned_m is not None or fs.name == "mocap":
            return False
        return self._ctx.armed and self._active.flags.safety_rank >= _ACTION_RANK[fs.action]

    def _apply_action(self, t_us: int, fs: ActiveFailsafe) -> None:
        ctx = self._ctx
        if fs.action is FailsafeAction.TERMINATE:
            self._terminated = True
            if ctx.armed:
                self._disarm(t_us, "Motors off: terminated")
            return
        if not ctx.armed:
            return
        mode = fs.action.mode
        assert mode is not None
        if fs.action is FailsafeAction.LAND_BLIND:
            self._enter_mode(t_us, FlightMode.LAND)
            self._landing.descend_blind(ctx)
        elif fs.target_ned_m is not None:
            # From where the vehicle is, never from its last setpoint: that may be the very
            # target beyond the wall that took it out (issue 13).
            assert ctx.estimate is not None
            here = np.array(ctx.estimate.pos_ned_m, dtype=float)
            self._enter_mode(t_us, FlightMode.HOLD)
            self._hold.go_to(here, fs.target_ned_m, leg_limits(ctx.guidance_cfg), 0.0)
        elif mode is not self._active.identity:
            self._enter_mode(t_us, mode)

    def _auto_disarm(self, t_us: int) -> None:
        ctx = self._ctx
        if not ctx.armed:
            return
        if ctx.landed and ctx.touchdown_t_us is not None:
            if (t_us - ctx.touchdown_t_us) * 1e-6 >= self._p["COM_DISARM_LAND"]:
                self._disarm(t_us, "Landed, disarmed")
            return
        prflt_s = self._p["COM_DISARM_PRFLT"]
        if (
            prflt_s > 0.0
            and not ctx.land.ever_airborne
            and (t_us - self._ground_since_t_us) * 1e-6 >= prflt_s
        ):
            self._disarm(t_us, "No takeoff, disarmed")

    def _prearm_checks(self) -> tuple[str, ...]:
        ctx = self._ctx
        active = [fs.name for fs in self._fs_active if fs.name != "terminate"]
        failures = list(
            prearm_failures(
                ctx.estimate, self._battery_v, active, self._p, self._terminated, self._fcfg
            )
        )
        if self._nav_age_s > NAV_STALE_S:
            failures.append("PREARM: estimate stale")
        if not self._active.flags.armable:
            failures.append(f"PREARM: arming not allowed in {self._active.identity.name}")
        if why := self._active.prearm_problem(ctx, self._t_us or 0):
            failures.append(why)
        return tuple(failures)

    # ------------------------------------------------------------------ queries
    def status(self) -> CommanderStatus:
        ctx = self._ctx
        landed = LandedState.ON_GROUND if ctx.landed else LandedState.IN_AIR
        phase = self._active.landed_state(ctx) if ctx.armed else None
        if phase is LandedState.TAKEOFF or (phase is LandedState.LANDING and not ctx.landed):
            landed = phase
        top = self._fs_active[0].name if self._fs_active else self._fs_shown
        flock = self._flock if self._flock is not None and self._active is self._flock else None
        return CommanderStatus(
            mode=self._active.identity,
            armed=ctx.armed,
            landed=landed,
            home_ned_m=ctx.home_ned_m.copy(),
            # len(items) once finished: MAVLink's "current == count" (mission complete).
            mission_current=-1 if ctx.mission is None else ctx.mission.current_seq,
            mission_count=len(self._mission_items),
            failsafe=top,
            prearm_ok=not self._prearm,
            prearm_failures=self._prearm,
            setpoint=ctx.setpoint,
            terminated=self._terminated,
            events=tuple(ctx.events),
            flock_offset=ctx.flock_offset,
            reboot_requested=self._reboot,
            separation=self._separation.status,
            flock=None if flock is None else flock.output,
            flock_lost_frames=ctx.lost_frames - (0 if flock is None else flock.lost_at_entry),
        )

    @property
    def reboot_requested(self) -> RebootRequest:
        return self._reboot

    def take_events(self) -> list[Event]:
        out, self._ctx.events = self._ctx.events, []
        return out

    def take_reached(self) -> list[int]:
        out, self._ctx.reached = self._ctx.reached, []
        return out

    @property
    def neighbors(self) -> NeighborTable:
        return self._neighbors

    # ------------------------------------------------------------------ inputs
    def gcs_heartbeat(self, t_us: int) -> None:
        t = int(t_us)
        if self._gcs_last_t_us is None or t > self._gcs_last_t_us:
            self._gcs_last_t_us = t

    def manual_input(self, sticks: ManualInput) -> None:
        """Raises ValueError (and keeps the previous sticks) when a stick is out of range."""
        why = check_sticks(sticks)
        if why is not None:
            raise ValueError(why)
        self._ctx.sticks = sticks

    def offboard_setpoint(self, t_us: int, setpoint: Setpoint) -> CommandResult:
        """A position beyond the fence's breach line is clamped to the nearest point inside
        (a stream is not refused item by item); the first of a run of them says so."""
        if setpoint.pos_ned_m is not None:
            pos = np.asarray(setpoint.pos_ned_m, dtype=float)
            fence = fence_of(self._fcfg)
            clamped = fence.clamped(pos) if fence.refusal(pos) else pos
            outside = not np.array_equal(clamped, pos, equal_nan=True)
            if outside and not self._offboard_clamped:
                self._ctx.event(
                    int(t_us), Severity.WARNING, "OFFBOARD target outside arena, clamped"
                )
            self._offboard_clamped = outside
            if outside:
                setpoint = replace(setpoint, pos_ned_m=clamped)
        why = self._ctx.offboard.push(int(t_us), setpoint)
        return ACCEPTED if why is None else _denied(why)

    def neighbor_reports(self, frame: NeighborFrame) -> None:
        self._neighbors.add(frame)
        # The vehicle learns its own system id from the relay (the separation's priority).
        self._ctx.own_sysid = self._separation.own_sysid = frame.for_sysid
        self._neighbor_frame_t_us = self._t_us

    # ------------------------------------------------------------------ commands
    def arm(self, t_us: int, force: bool = False) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if ctx.armed:
            return ACCEPTED
        if ctx.estimate is None:
            return _denied("PREARM: no estimate")
        if not self._active.flags.armable:
            return _denied(f"PREARM: arming not allowed in {self._active.identity.name}")
        if not force:
            failures = self._prearm_checks()
            if failures:
                return _denied(failures[0])
        ctx.armed = True
        self._terminated = False
        self._fs_applied = None
        self._fs_shown = ""
        self._ground_since_t_us = t_us
        ctx.touchdown_t_us = None
        ctx.cruise_mps = None
        here = np.array(ctx.estimate.pos_ned_m, dtype=float)
        if not self._home_explicit and np.all(np.isfinite(here)):
            # (A forced arming without a position keeps the last home: a NaN home would make
            # every leg to or above it unflyable.)
            ctx.home_ned_m = here
        ctx.land.reset()
        self._fs.reset()
        ctx.setpoint = IDLE
        self._enter_mode(t_us, self._active.identity)
        ctx.event(t_us, Severity.INFO, "Armed" + (" (forced)" if force else ""))
        return ACCEPTED

    def _disarm(self, t_us: int, text: str) -> None:
        ctx = self._ctx
        ctx.armed = False
        self._home_explicit = False
        ctx.touchdown_t_us = None
        self._active.exit(ctx)
        self._paused_mode = None
        ctx.setpoint = IDLE
        self._fs.reset()
        if not self._terminated:
            self._fs_applied = None
            self._fs_active = []
        self._fs_shown = "terminate" if self._terminated else ""
        if not self._active.flags.armable:
            self._active = self._hold  # so the next arming needs no mode change
        ctx.event(t_us, Severity.CRITICAL if self._terminated else Severity.INFO, text)

    def disarm(self, t_us: int, force: bool = False) -> CommandResult:
        t_us = self._now(t_us)
        if not self._ctx.armed:
            return ACCEPTED
        if not force and not self._ctx.landed:
            return _denied("Disarm refused: in air")
        self._disarm(t_us, "Disarmed" + (" (forced)" if force else ""))
        return ACCEPTED

    def set_mode(self, t_us: int, mode: FlightMode) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        new = self._modes.get(mode)
        if new is None:
            return _denied(f"{mode.name.lower()} mode not available")
        if new is self._active:
            return ACCEPTED
        if ctx.estimate is None:
            return CommandResult(RESULT_TEMPORARILY_REJECTED, "no estimate yet")
        if ctx.armed and (blocked := self._failsafe_blocks(mode)):
            return _denied(blocked)
        if why := new.entry_problem(ctx, t_us):
            return _denied(why)
        if mode is FlightMode.MISSION:
            # Selecting MISSION is MISSION_START at the current item (a finished mission starts
            # again from the first).
            seq = ctx.mission.current_seq if ctx.mission else 0
            return self.mission_start(t_us, seq if 0 <= seq < len(self._mission_items) else 0)
        if ctx.armed:
            self._fs_shown = ""
            self._enter_mode(t_us, mode)
        else:
            self._active = new  # entered when armed
            ctx.event(t_us, Severity.INFO, f"Mode {mode.name}")
        return ACCEPTED

    def takeoff(self, t_us: int, alt_m: float) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if not ctx.armed:
            return _denied("Takeoff refused: not armed")
        if math.isnan(alt_m):
            alt_m = ctx.guidance_cfg.takeoff_alt_m  # MAVLink: NaN altitude = the default
        if why := ctx.position_problem():
            return _denied(f"Takeoff refused: {why}")
        # The highest takeoff height keeps the vehicle below the fence's breach line.
        home_alt_m = -float(ctx.home_ned_m[2])
        fcfg = self._fcfg
        alt_max_m = fcfg.fence_alt_m - fcfg.fence_margin_m - home_alt_m
        if not (math.isfinite(alt_m) and 0.0 < alt_m < alt_max_m):
            return _denied(f"Takeoff refused: altitude {alt_m:g} m")
        blocked = self._failsafe_blocks(FlightMode.TAKEOFF)
        if blocked:
            return _denied(blocked)
        top = np.array(ctx.nav.pos_ned_m, dtype=float)
        top[2] = ctx.home_ned_m[2] - alt_m
        if refused := self._stale_refusal("Takeoff", top):
            return refused
        self._fs_shown = ""
        self._enter_mode(t_us, FlightMode.TAKEOFF)
        self._takeoff.climb_to(ctx, float(alt_m))
        return ACCEPTED

    def land(self, t_us: int) -> CommandResult:
        t_us = self._now(t_us)
        if not self._ctx.armed:
            return _denied("Land refused: not armed")
        if self._active is not self._landing:
            self._fs_shown = ""
            self._enter_mode(t_us, FlightMode.LAND)
        return ACCEPTED

    def return_to_launch(self, t_us: int) -> CommandResult:
        return self.set_mode(t_us, FlightMode.RETURN)

    def mission_start(self, t_us: int, first: int = 0) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if not self._mission_items or ctx.mission is None:
            return _denied("Mission refused: no mission")
        if not 0 <= first < len(self._mission_items):
            return _denied(f"Mission refused: no item {first}")
        if not ctx.armed:
            return _denied("Mission refused: not armed")
        if why := ctx.position_problem():
            return _denied(f"Mission refused: {why}")
        blocked = self._failsafe_blocks(FlightMode.MISSION)
        if blocked:
            return _denied(blocked)
        first_pos = self._mission_items[first].pos_ned_m
        if first_pos is not None and (refused := self._stale_refusal("Mission", first_pos)):
            return refused
        ctx.mission = MissionRunner(self._mission_items)
        ctx.mission.current_seq = first
        self._fs_shown = ""
        self._enter_mode(t_us, FlightMode.MISSION)
        return ACCEPTED

    def set_mission(self, items: list[MissionItem]) -> CommandResult:
        why = validate_mission(items)
        fence = fence_of(self._fcfg)
        for item in items:
            if why is None and item.pos_ned_m is not None:
                why = fence.refusal(item.pos_ned_m, f"item {item.seq}") or None
        if why is not None:
            return _denied(f"Mission refused: {why}")
        ctx = self._ctx
        self._mission_items = list(items)
        ctx.mission = MissionRunner(self._mission_items) if items else None
        if self._active.identity is FlightMode.MISSION and ctx.armed and self._t_us is not None:
            flown = FlightMode.HOLD if ctx.mission is None else FlightMode.MISSION
            self._enter_mode(self._t_us, flown)
        return ACCEPTED

    def set_mission_current(self, t_us: int, seq: int) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if ctx.mission is None or not 0 <= seq < len(self._mission_items):
            return _denied(f"No mission item {seq}")
        ctx.mission.current_seq = seq
        if self._active.identity is FlightMode.MISSION and ctx.armed:
            self._enter_mode(t_us, FlightMode.MISSION)
        return ACCEPTED

    def reposition(self, t_us: int, pos_ned_m: np.ndarray, yaw_rad: float | None) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if not ctx.armed or ctx.landed:
            return _denied("Reposition refused: not flying")
        if why := ctx.position_problem():
            return _denied(f"Reposition refused: {why}")
        target = np.array(pos_ned_m, dtype=float).reshape(-1)
        if target.shape != (3,) or np.any(np.isinf(target)):
            return _denied("Reposition refused: bad position")
        here = ctx.setpoint_pos()
        target = np.where(np.isnan(target), here, target)  # NaN: keep that coordinate
        if fence_breach(target, self._fcfg):
            return _denied("Reposition refused: outside arena")
        if yaw_rad is not None and not math.isfinite(yaw_rad):
            return _denied("Reposition refused: bad yaw")
        if self._active.identity is FlightMode.FLOCK:
            # In FLOCK a reposition moves the flock's goal: the reference migrates there.
            ctx.flock_goal_ned_m = target
            ctx.event(t_us, Severity.INFO, "Flock goal set")
            return ACCEPTED
        blocked = self._failsafe_blocks(FlightMode.HOLD)
        if blocked:
            return _denied(blocked)
        if refused := self._stale_refusal("Reposition", target):
            return refused
        self._fs_shown = ""
        self._enter_mode(t_us, FlightMode.HOLD)
        gcfg = ctx.guidance_cfg
        self._hold.go_to(here, target, leg_limits(gcfg, ctx.cruise_mps), gcfg.acceptance_m)
        if yaw_rad is not None:
            ctx.yaw.set_target(yaw_rad)
        return ACCEPTED

    def change_speed(self, t_us: int, speed_mps: float) -> CommandResult:
        ctx = self._ctx
        if speed_mps == -1.0:
            return ACCEPTED  # MAVLink: -1 = no change
        if not (math.isfinite(speed_mps) and 0.0 < speed_mps <= ctx.guidance_cfg.speed_max_mps):
            return _denied(f"Speed {speed_mps:g} m/s refused")
        ctx.cruise_mps = float(speed_mps)
        self._active.speed_changed(ctx)
        if ctx.mission is not None:
            ctx.mission.set_cruise(ctx.cruise_mps)
        return ACCEPTED

    def condition_yaw(self, t_us: int, yaw_rad: float, relative: bool) -> CommandResult:
        ctx = self._ctx
        if not math.isfinite(yaw_rad):
            return _denied("Yaw refused: not finite")
        if not ctx.armed or not self._active.flags.automatic:
            return _denied("Yaw refused: needs an auto mode")
        ctx.yaw.set_target(ctx.yaw.yaw_rad + yaw_rad if relative else yaw_rad)
        return ACCEPTED

    def set_home(self, t_us: int, pos_ned_m: np.ndarray | None) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if pos_ned_m is None:
            if ctx.estimate is None:
                return CommandResult(RESULT_TEMPORARILY_REJECTED, "no estimate yet")
            home = np.array(ctx.estimate.pos_ned_m, dtype=float)
        else:
            home = np.array(pos_ned_m, dtype=float).reshape(-1)
        if home.shape != (3,) or not np.all(np.isfinite(home)):
            return _denied("Home refused: bad position")
        if fence_breach(home, self._fcfg):
            return _denied("Home refused: outside arena")
        ctx.home_ned_m = home
        self._home_explicit = True
        ctx.event(t_us, Severity.INFO, "Home set")
        return ACCEPTED

    def pause_continue(self, t_us: int, pause: bool) -> CommandResult:
        t_us = self._now(t_us)
        ctx = self._ctx
        if not ctx.armed:
            return _denied("Pause refused: not armed")
        if pause:
            if self._active is self._hold:
                return ACCEPTED  # holding already
            if not self._active.flags.automatic:
                return _denied("Pause refused: not in an auto mode")
            paused = self._active.identity
            self._enter_mode(t_us, FlightMode.HOLD)
            self._paused_mode = paused
            return ACCEPTED
        if self._active is not self._hold or self._paused_mode is None:
            return _denied("Continue refused: nothing paused")
        if why := ctx.position_problem():
            return _denied(f"Continue refused: {why}")
        mission = ctx.mission
        if self._paused_mode is FlightMode.MISSION and mission and mission.finished:
            return _denied("Continue refused: mission finished")
        mode, self._paused_mode = self._paused_mode, None
        blocked = self._failsafe_blocks(mode)
        if blocked:
            return _denied(blocked)
        self._enter_mode(t_us, mode)
        return ACCEPTED

    def terminate(self, t_us: int) -> CommandResult:
        t_us = self._now(t_us)
        self._terminated = True
        if self._fs_applied != ("terminate", FailsafeAction.TERMINATE):
            self._fs_applied = ("terminate", FailsafeAction.TERMINATE)
            self._fs_shown = "terminate"
            self._ctx.event(t_us, Severity.CRITICAL, "Failsafe: flight termination")
            if self._ctx.armed:
                self._disarm(t_us, "Motors off: terminated")
        return ACCEPTED

    def set_flock_offset(self, t_us: int, offset: FlockOffset) -> CommandResult:
        why = flock_offset_problem(offset)
        if why is not None:
            # Not cut to one STATUSTEXT: the vector can be long, and the endpoint chunks it.
            return CommandResult(RESULT_DENIED, why)
        leader = offset.leader_sysid
        if offset.reference is FlockReference.LEADER and leader != self._ctx.own_sysid:
            heard = self._neighbors.fresh(self._now(t_us), self._ctx.separation_cfg.forget_s)
            if all(n.sysid != leader for n in heard):
                return _denied(f"flock leader {leader} not heard")
        self._ctx.flock_offset = normalised(offset)
        return ACCEPTED

    def request_reboot(self, t_us: int, request: RebootRequest) -> CommandResult:
        if request is RebootRequest.NONE:
            return ACCEPTED
        if self._ctx.armed:
            return _denied("no reboot while armed")
        self._reboot = request
        return ACCEPTED

    # ------------------------------------------------------------------ extras for the runtime
    @property
    def mode(self) -> FlightMode:
        return self._active.identity

    @property
    def armed(self) -> bool:
        return self._ctx.armed

    def alt_above_home_m(self) -> float:
        """Height of the last estimate above home (m, up); NaN before the first step."""
        nav = self._ctx.estimate
        if nav is None:
            return math.nan
        return alt_above_home_m(np.asarray(nav.pos_ned_m), self._ctx.home_ned_m)
