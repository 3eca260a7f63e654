"""The commander: arming, flight modes, guidance and failsafes of one helicopter.

Implements autopilot.commander_api.CommanderApi. Pure: every call carries t_us of the autopilot's
clock (step() takes it from nav.t_us); no clocks, sockets, threads or prints. The MAVLink endpoint
turns these results into COMMAND_ACK / STATUSTEXT; the runtime loop calls step() once per control
cycle and hands the setpoint to the controller.

Arena NED, SI units; altitude above home = -(z - home_z). Home defaults to where the vehicle arms.
Conventions of the setpoints produced: see guidance/maneuvers.py (NaN components of pos/vel mean
"axis not controlled") and guidance/manual.py (stick modes).

Modes (FlightMode) and what they do:
    MANUAL      sticks -> roll/pitch angle, collective, yaw rate (data-collection flights)
    STABILIZED  as MANUAL, heading held when the yaw stick is centred
    ALTCTL      sticks -> attitude, throttle -> climb rate about a held altitude
    POSCTL      sticks -> horizontal velocity and climb rate; centred sticks hold position
    HOLD        hold the braking point where entered (a DO_REPOSITION flies to its target)
    TAKEOFF     climb at MPC_Z_VEL_UP to the height above home, then HOLD   (needs armed)
    LAND        descend (MPC_Z_VEL_DN, then MPC_LAND_SPEED below MPC_LAND_ALT); touchdown from
                the land detector; disarm COM_DISARM_LAND later
    RETURN      climb to RTL_RETURN_ALT if lower, fly home, land
    MISSION     guidance/mission.py; at the end hold or land (MIS_END_ACTION)
    OFFBOARD    the offboard stream; entered only while it is fresh (COM_OF_RATE_MIN)
    FLOCK       refused ("flock mode not available") until the flocking issue lands
Arming only in HOLD, POSCTL, MANUAL, STABILIZED and ALTCTL, after the prearm checks
(autopilot/prearm.py); failsafes and their precedence: autopilot/failsafe.py, docs/failsafes.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import replace

import numpy as np

from autopilot.commander_api import (
    ACCEPTED,
    RESULT_DENIED,
    RESULT_TEMPORARILY_REJECTED,
    CommanderStatus,
    CommandResult,
    Event,
    LandedState,
    ManualInput,
    MissionItem,
    Severity,
)
from autopilot.failsafe import (
    FAILSAFE_PARAMS,
    NAV_STALE_S,
    POSITION_MODES,
    ActiveFailsafe,
    FailsafeAction,
    FailsafeConfig,
    FailsafeInputs,
    FailsafeMonitor,
    fence_breach,
    fence_of,
)
from autopilot.guidance.land_detector import LAND_DETECTOR_PARAMS, LandDetector
from autopilot.guidance.maneuvers import (
    GoTo,
    Hold,
    Land,
    Maneuver,
    Return,
    Track,
    alt_above_home_m,
    braking_point,
    leg_limits,
    takeoff,
)
from autopilot.guidance.manual import StickModes, centred_throttle, check_sticks
from autopilot.guidance.mission import MissionRunner, validate_mission
from autopilot.guidance.offboard import OFFBOARD_PARAMS, OffboardStream
from autopilot.guidance.params import GUIDANCE_PARAMS, GuidanceConfig
from autopilot.guidance.trajectory import YawPlanner
from autopilot.modes import FlightMode
from autopilot.nav_state import NavState
from autopilot.params import ParamGroup, ParamSpec
from autopilot.prearm import PREARM_PARAMS, prearm_failures
from autopilot.setpoint import Setpoint

COMMANDER_OWN_PARAMS = ParamGroup(
    ParamSpec("COM_DISARM_LAND", 2.0, 0.0, 20.0, "s", "Disarm this long after touchdown"),
    ParamSpec("COM_DISARM_PRFLT", 10.0, 0.0, 60.0, "s", "Disarm if no takeoff this long (0 off)"),
)

COMMANDER_PARAMS: tuple[ParamGroup, ...] = (
    GUIDANCE_PARAMS,
    LAND_DETECTOR_PARAMS,
    OFFBOARD_PARAMS,
    FAILSAFE_PARAMS,
    PREARM_PARAMS,
    COMMANDER_OWN_PARAMS,
)

ARMABLE_MODES = frozenset(
    {
        FlightMode.HOLD,
        FlightMode.POSCTL,
        FlightMode.MANUAL,
        FlightMode.STABILIZED,
        FlightMode.ALTCTL,
    }
)
STICK_MODES = frozenset(
    {FlightMode.MANUAL, FlightMode.STABILIZED, FlightMode.ALTCTL, FlightMode.POSCTL}
)
AUTO_MODES = frozenset(
    {FlightMode.HOLD, FlightMode.TAKEOFF, FlightMode.LAND, FlightMode.RETURN, FlightMode.MISSION}
)
# How "safe" a mode is as a failsafe answer: a user may pick a mode during a failsafe only if it is
# at least as safe as the failsafe's action (so RETURN -> LAND is allowed, RETURN -> MISSION not).
_SAFETY_RANK = {FlightMode.HOLD: 1, FlightMode.RETURN: 2, FlightMode.LAND: 3}
_ACTION_RANK = {
    FailsafeAction.HOLD: 1,
    FailsafeAction.RETURN: 2,
    FailsafeAction.LAND: 3,
    FailsafeAction.LAND_BLIND: 3,
    FailsafeAction.TERMINATE: 4,
}
_CENTRED_STICKS = (0.0, 0.0, 0.5, 0.0)  # pitch, roll, throttle, yaw
_IDLE = Setpoint(idle=True)


def _denied(text: str) -> CommandResult:
    return CommandResult(RESULT_DENIED, text[:50])


class _Params(Mapping[str, float]):
    """The commander's view of the parameters: values from the given mapping (live, so a
    ParamRegistry change takes effect on the next step), declared defaults for names it lacks."""

    def __init__(self, source: Mapping[str, float]) -> None:
        self._source = source
        self._specs = {spec.name: spec for group in COMMANDER_PARAMS for spec in group}
        for name, spec in self._specs.items():
            if name in source:
                spec.check(source[name])  # raises ParamError: refuse a bad value at once

    def __getitem__(self, name: str) -> float:
        if name in self._source:
            return float(self._source[name])
        return self._specs[name].default

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    @property
    def revision(self) -> int | None:
        rev = getattr(self._source, "revision", None)
        return rev if isinstance(rev, int) else None


class Commander:
    """Modes, guidance, failsafes and arming of one vehicle (implements CommanderApi)."""

    def __init__(self, params: Mapping[str, float]) -> None:
        self._p = _Params(params)
        self._cfg_rev: int | None = None
        self._gcfg = GuidanceConfig.from_params(self._p)
        self._fcfg = FailsafeConfig.from_params(self._p)

        self._mode = FlightMode.HOLD
        self._armed = False
        self._terminated = False
        self._home_ned_m = np.zeros(3)
        self._home_explicit = False
        self._nav: NavState | None = None
        self._t_us: int | None = None
        self._battery_v = math.nan
        self._nav_age_s = 0.0
        self._ground_since_t_us = 0  # armed (or last asked to lift off) at
        self._touchdown_t_us: int | None = None

        self._land = LandDetector()
        self._fs = FailsafeMonitor()
        self._fs_applied: tuple[str, FailsafeAction] | None = None
        self._fs_shown = ""  # failsafe name kept on display until the user picks a mode
        self._fs_active: list[ActiveFailsafe] = []
        self._fs_seen: set[str] = set()

        self._gcs_last_t_us: int | None = None
        self._sticks: ManualInput | None = None
        self._offboard = OffboardStream()
        self._offboard_clamped = False  # the last OFFBOARD position was beyond the fence
        self._stick_modes = StickModes()
        self._stick_ground_hold = True

        self._maneuver: Maneuver | None = None
        self._takeoff_pending = False
        self._mission_items: list[MissionItem] = []
        self._mission: MissionRunner | None = None
        self._mission_end_done = False
        self._cruise_mps: float | None = None
        self._yaw = YawPlanner(0.0, self._gcfg.yaw_rate_auto_radps)
        self._offboard_yaw_rad = 0.0
        self._paused_mode: FlightMode | None = None

        self._events: list[Event] = []
        self._reached: list[int] = []
        self._prearm: tuple[str, ...] = ("PREARM: no estimate",)
        self._setpoint: Setpoint = _IDLE

    # ------------------------------------------------------------------ helpers
    def _event(self, t_us: int, severity: Severity, text: str) -> None:
        self._events.append(Event(int(t_us), severity, text[:50]))

    def _configs(self) -> None:
        rev = self._p.revision
        if rev is None or rev != self._cfg_rev:
            self._gcfg = GuidanceConfig.from_params(self._p)
            self._fcfg = FailsafeConfig.from_params(self._p)
            self._yaw.rate_radps = self._gcfg.yaw_rate_auto_radps
            self._cfg_rev = rev

    def _now(self, t_us: int) -> int:
        return int(t_us) if self._t_us is None else max(int(t_us), self._t_us)

    def _sticks_or_centre(self, t_us: int) -> ManualInput:
        if self._sticks is None:
            return ManualInput(t_us, *_CENTRED_STICKS)
        return self._sticks

    def _manual_age_s(self, t_us: int) -> float:
        return math.inf if self._sticks is None else (t_us - self._sticks.t_us) * 1e-6

    def _setpoint_pos(self) -> np.ndarray:
        """Where the last position setpoint was (continuity of new legs), else the vehicle."""
        assert self._nav is not None
        sp = self._setpoint.pos_ned_m
        if sp is not None and np.all(np.isfinite(sp)) and not self._setpoint.idle:
            return np.array(sp, dtype=float)
        return np.array(self._nav.pos_ned_m, dtype=float)

    def _position_ok(self) -> bool:
        """The estimate has a finite position and velocity to fly auto modes on."""
        nav = self._nav
        return (
            nav is not None
            and bool(np.all(np.isfinite(nav.pos_ned_m)))
            and bool(np.all(np.isfinite(nav.vel_ned_mps)))
        )

    def _position_problem(self) -> str:
        """Why a position mode may not be entered now ("" when it may)."""
        if not self._position_ok():
            return "no position estimate"
        assert self._nav is not None
        if not self._nav.health.mocap_age_s <= self._fcfg.mocap_loss_s:
            return "mocap stale"
        return ""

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
            rank = _SAFETY_RANK.get(mode, 0)
            if fs.name == "geofence" and mode is FlightMode.HOLD:
                rank = 0  # holding outside the fence is no recovery
            if rank < need:
                return f"{mode.name} refused: failsafe {fs.name}"
        return None

    # ------------------------------------------------------------------ mode entry (no checks)
    def _enter_mode(self, t_us: int, mode: FlightMode, *, alt_m: float | None = None) -> None:
        nav = self._nav
        assert nav is not None
        cfg = self._gcfg
        changed = mode is not self._mode
        self._mode = mode
        self._maneuver = None
        self._takeoff_pending = False
        self._mission_end_done = False
        if mode is not FlightMode.HOLD:
            self._paused_mode = None
        if mode in STICK_MODES or mode in (
            FlightMode.TAKEOFF,
            FlightMode.MISSION,
            FlightMode.OFFBOARD,
        ):
            # Modes that may lift off: forget an earlier touchdown and restart the no-takeoff
            # disarm timer, or the vehicle could disarm while it is still spooling up.
            self._touchdown_t_us = None
            self._ground_since_t_us = t_us
        yaw_now = self._setpoint.yaw_rad if self._setpoint.yaw_rad is not None else nav.yaw_rad
        if not math.isfinite(yaw_now):
            yaw_now = 0.0
        self._yaw = YawPlanner(yaw_now, cfg.yaw_rate_auto_radps)
        if mode in AUTO_MODES and not self._position_ok():
            # Only failsafes get here without a position (commands are refused first): hold on
            # velocity alone, or descend on velocity alone for anything that would land.
            if mode is FlightMode.HOLD:
                self._maneuver = Hold(np.full(3, math.nan))
            else:
                self._mode = FlightMode.LAND
                self._maneuver = Land(nav.pos_ned_m, None, self._home_ned_m, cfg)
            if changed:
                self._event(t_us, Severity.INFO, f"Mode {self._mode.name} (no position)")
            return
        if mode is FlightMode.HOLD:
            self._maneuver = Hold(braking_point(nav, cfg.accel_xy_mps2))
        elif mode is FlightMode.TAKEOFF:
            alt = cfg.takeoff_alt_m if alt_m is None else alt_m
            self._maneuver = takeoff(nav, self._home_ned_m, alt, cfg)
            self._takeoff_pending = True
        elif mode is FlightMode.LAND:
            xy = braking_point(nav, cfg.accel_xy_mps2)
            self._maneuver = Land(nav.pos_ned_m, xy, self._home_ned_m, cfg)
            if self._land.landed:
                self._touchdown_t_us = t_us
        elif mode is FlightMode.RETURN:
            self._maneuver = Return(nav.pos_ned_m, self._home_ned_m, cfg, self._cruise_mps)
            if self._land.landed:
                self._touchdown_t_us = t_us
        elif mode is FlightMode.MISSION:
            assert self._mission is not None
            seq = self._mission.current_seq
            seq = seq if 0 <= seq < self._mission.count else 0  # finished: from the start
            self._mission.start(
                seq, nav, self._setpoint_pos(), self._home_ned_m, cfg, self._land.landed
            )
            if self._cruise_mps is not None and self._mission.cruise_mps is None:
                self._mission.set_cruise(self._cruise_mps)
        elif mode is FlightMode.OFFBOARD:
            self._offboard_yaw_rad = nav.yaw_rad
        elif mode in STICK_MODES:
            self._stick_modes.reset(nav)
            self._stick_ground_hold = self._land.landed
        if changed:
            self._event(t_us, Severity.INFO, f"Mode {mode.name}")

    # ------------------------------------------------------------------ the control step
    def step(self, nav: NavState, battery_voltage_v: float, t_us: int | None = None) -> Setpoint:
        """CommanderApi.step. t_us (optional, an extension): the loop's clock (the HAL frame's
        time). Given, the commander's timers run on it and an estimate that stops advancing
        (no IMU samples) is seen as stale; without it the clock is nav.t_us."""
        nav_t_us = int(nav.t_us)
        t_us = nav_t_us if t_us is None else int(t_us)
        if self._t_us is not None and t_us < self._t_us:
            raise ValueError(f"step at t_us {t_us} is before the last step ({self._t_us})")
        self._nav_age_s = max(t_us - nav_t_us, 0) * 1e-6
        pos = np.asarray(nav.pos_ned_m, dtype=float)
        if pos.shape != (3,) or np.asarray(nav.q_ned_frd).shape != (4,):
            raise ValueError("nav.pos_ned_m must have shape (3,) and nav.q_ned_frd shape (4,)")
        dt_s = 0.0 if self._t_us is None else (t_us - self._t_us) * 1e-6
        self._t_us = t_us
        self._nav = nav
        self._battery_v = float(battery_voltage_v)
        self._configs()

        if self._armed and self._land.update(dt_s, nav, self._home_ned_m, self._p):
            self._touchdown_t_us = t_us
            self._event(t_us, Severity.INFO, "Touchdown")
            if self._mode is FlightMode.MISSION and self._mission is not None:
                self._mission.notify_landed()
                self._reached.extend(self._mission.take_reached())

        self._run_failsafes(t_us, nav)

        flying = self._armed and not self._terminated
        self._setpoint = self._fenced(self._guidance(t_us, dt_s, nav), nav) if flying else _IDLE
        self._auto_disarm(t_us)
        if not self._armed:
            self._setpoint = _IDLE
        self._prearm = self._prearm_checks()
        return self._setpoint

    def _fenced(self, sp: Setpoint, nav: NavState) -> Setpoint:
        """The one exit of every mode's setpoint: a velocity toward the arena wall is cut so the
        vehicle can stop before the breach line (guidance/fence.py)."""
        if sp.vel_ned_mps is None or sp.idle:
            return sp
        vel = fence_of(self._fcfg).limit_velocity(
            nav.pos_ned_m, sp.vel_ned_mps, self._gcfg.accel_xy_mps2, self._gcfg.accel_z_mps2
        )
        return (
            sp
            if np.array_equal(vel, sp.vel_ned_mps, equal_nan=True)
            else replace(sp, vel_ned_mps=vel)
        )

    def _run_failsafes(self, t_us: int, nav: NavState) -> None:
        inputs = FailsafeInputs(
            t_us=t_us,
            armed=self._armed,
            mode=self._mode,
            nav=nav,
            battery_voltage_v=self._battery_v,
            gcs_last_t_us=self._gcs_last_t_us,
            offboard_age_s=self._offboard.age_s(t_us),
            manual_age_s=self._manual_age_s(t_us),
            terminate_requested=self._terminated,
            nav_age_s=self._nav_age_s,
        )
        active = self._fs.update(inputs, self._fcfg)
        self._fs_active = active
        names = {a.name for a in active}
        top = active[0] if active else None
        for fs in active[1:]:
            if fs.name not in self._fs_seen and top is not None:
                self._event(t_us, Severity.WARNING, f"{fs.name} failsafe under {top.name}")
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
            self._event(t_us, top.severity, f"{cause}, continuing {self._mode.name}")
            return
        self._event(t_us, top.severity, top.text)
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
        return self._armed and _SAFETY_RANK.get(self._mode, 0) >= _ACTION_RANK[fs.action]

    def _apply_action(self, t_us: int, fs: ActiveFailsafe) -> None:
        if fs.action is FailsafeAction.TERMINATE:
            self._terminated = True
            if self._armed:
                self._disarm(t_us, "Motors off: terminated")
            return
        if not self._armed:
            return
        mode = fs.action.mode
        assert mode is not None
        if fs.action is FailsafeAction.LAND_BLIND:
            self._enter_mode(t_us, FlightMode.LAND)
            assert self._nav is not None
            self._maneuver = Land(self._nav.pos_ned_m, None, self._home_ned_m, self._gcfg)
        elif fs.target_ned_m is not None:
            # From where the vehicle is, never from its last setpoint: that may be the very
            # target beyond the wall that took it out (issue 13).
            assert self._nav is not None
            self._enter_mode(t_us, FlightMode.HOLD)
            self._maneuver = GoTo(
                np.array(self._nav.pos_ned_m, dtype=float),
                fs.target_ned_m,
                leg_limits(self._gcfg),
                0.0,
            )
        elif mode is not self._mode:
            self._enter_mode(t_us, mode)

    def _auto_disarm(self, t_us: int) -> None:
        if not self._armed:
            return
        if self._land.landed and self._touchdown_t_us is not None:
            if (t_us - self._touchdown_t_us) * 1e-6 >= self._p["COM_DISARM_LAND"]:
                self._disarm(t_us, "Landed, disarmed")
            return
        prflt_s = self._p["COM_DISARM_PRFLT"]
        if (
            prflt_s > 0.0
            and not self._land.ever_airborne
            and (t_us - self._ground_since_t_us) * 1e-6 >= prflt_s
        ):
            self._disarm(t_us, "No takeoff, disarmed")

    def _guidance(self, t_us: int, dt_s: float, nav: NavState) -> Setpoint:
        cfg = self._gcfg
        mode = self._mode
        on_ground = self._land.landed
        if mode in STICK_MODES:
            sticks = self._sticks_or_centre(t_us)
            if mode is FlightMode.MANUAL:
                return self._stick_modes.manual(sticks, cfg)
            if mode is FlightMode.STABILIZED:
                return self._stick_modes.stabilized(dt_s, nav, sticks, cfg)
            if self._stick_ground_hold:
                # Idle on the ground until the throttle asks for a climb, then fly from here.
                if centred_throttle(sticks.throttle, cfg.stick_deadzone) <= 0.0:
                    return _IDLE
                self._stick_ground_hold = False
                self._stick_modes.reset(nav)
            if mode is FlightMode.ALTCTL:
                return self._stick_modes.altctl(dt_s, nav, sticks, cfg)
            return self._stick_modes.posctl(dt_s, nav, sticks, cfg)
        if mode is FlightMode.OFFBOARD:
            sp = self._offboard.latest
            assert sp is not None  # entry requires a fresh stream
            if sp.yaw_rad is None and sp.yaw_rate_radps is None:
                return Setpoint(
                    pos_ned_m=sp.pos_ned_m,
                    vel_ned_mps=sp.vel_ned_mps,
                    accel_ned_mps2=sp.accel_ned_mps2,
                    yaw_rad=self._offboard_yaw_rad,
                    roll_rad=sp.roll_rad,
                    pitch_rad=sp.pitch_rad,
                    thrust_frac=sp.thrust_frac,
                    idle=sp.idle,
                )
            return sp
        if mode is FlightMode.MISSION:
            return self._mission_guidance(t_us, dt_s, nav)
        if on_ground and mode in (FlightMode.HOLD, FlightMode.LAND, FlightMode.RETURN):
            return _IDLE
        if self._land.landed and self._touchdown_t_us is not None:
            return _IDLE
        assert self._maneuver is not None
        track = self._maneuver.step(dt_s, nav)
        if mode is FlightMode.TAKEOFF and self._takeoff_pending and self._maneuver.arrived(nav):
            end = self._maneuver.end_ned_m if isinstance(self._maneuver, GoTo) else track.pos_ned_m
            self._event(t_us, Severity.INFO, "Takeoff complete")
            self._enter_mode(t_us, FlightMode.HOLD)
            self._maneuver = Hold(end)
        return self._auto_setpoint(dt_s, track)

    def _auto_setpoint(self, dt_s: float, track: Track) -> Setpoint:
        yaw, yaw_rate = self._yaw.step(dt_s)
        return Setpoint(
            pos_ned_m=track.pos_ned_m,
            vel_ned_mps=track.vel_ned_mps,
            accel_ned_mps2=track.accel_ned_mps2,
            yaw_rad=yaw,
            yaw_rate_radps=yaw_rate,
        )

    def _mission_guidance(self, t_us: int, dt_s: float, nav: NavState) -> Setpoint:
        runner = self._mission
        assert runner is not None
        landed_done = runner.finished and self._land.landed
        track = None if landed_done else runner.step(dt_s, nav)
        self._reached.extend(runner.take_reached())
        if runner.yaw_target_rad is not None:
            self._yaw.set_target(runner.yaw_target_rad)
            runner.yaw_target_rad = None
        if runner.finished and not self._mission_end_done:
            self._mission_end_done = True
            last = runner.items[-1].command if runner.items else 0
            if self._gcfg.end_action_land and last not in (20, 21):
                self._event(t_us, Severity.INFO, "Mission complete, landing")
                self._enter_mode(t_us, FlightMode.LAND)
            else:
                self._event(t_us, Severity.INFO, "Mission complete")
        if track is None:
            return _IDLE
        if self._mode is not FlightMode.MISSION:
            return self._guidance(t_us, 0.0, nav)
        return self._auto_setpoint(dt_s, track)

    def _prearm_checks(self) -> tuple[str, ...]:
        active = [fs.name for fs in self._fs_active if fs.name != "terminate"]
        failures = list(
            prearm_failures(
                self._nav, self._battery_v, active, self._p, self._terminated, self._fcfg
            )
        )
        if self._nav_age_s > NAV_STALE_S:
            failures.append("PREARM: estimate stale")
        if self._mode not in ARMABLE_MODES:
            failures.append(f"PREARM: arming not allowed in {self._mode.name}")
        if self._mode in (FlightMode.MANUAL, FlightMode.STABILIZED, FlightMode.ALTCTL):
            age = self._manual_age_s(self._t_us or 0)
            if age > self._fcfg.manual_loss_s:
                failures.append("PREARM: no manual input")
            elif (
                self._sticks is not None
                and self._sticks.throttle > 0.1
                and (self._mode is not FlightMode.ALTCTL)
            ):
                failures.append("PREARM: throttle not low")
        return tuple(failures)

    # ------------------------------------------------------------------ queries
    def status(self) -> CommanderStatus:
        if not self._armed:
            landed = LandedState.ON_GROUND if self._land.landed else LandedState.IN_AIR
        elif self._mode is FlightMode.TAKEOFF:
            landed = LandedState.TAKEOFF
        elif not self._land.landed and self._is_landing():
            landed = LandedState.LANDING
        else:
            landed = LandedState.ON_GROUND if self._land.landed else LandedState.IN_AIR
        top = self._fs_active[0].name if self._fs_active else self._fs_shown
        return CommanderStatus(
            mode=self._mode,
            armed=self._armed,
            landed=landed,
            home_ned_m=self._home_ned_m.copy(),
            # len(items) once finished: MAVLink's "current == count" (mission complete).
            mission_current=-1 if self._mission is None else self._mission.current_seq,
            mission_count=len(self._mission_items),
            failsafe=top,
            prearm_ok=not self._prearm,
            prearm_failures=self._prearm,
            setpoint=self._setpoint,
            terminated=self._terminated,
            events=tuple(self._events),
        )

    def _is_landing(self) -> bool:
        if self._mode is FlightMode.LAND:
            return True
        if self._mode is FlightMode.RETURN and isinstance(self._maneuver, Return):
            return self._maneuver.phase == "land"
        return (
            self._mode is FlightMode.MISSION and self._mission is not None and self._mission.landing
        )

    def take_events(self) -> list[Event]:
        out, self._events = self._events, []
        return out

    def take_reached(self) -> list[int]:
        out, self._reached = self._reached, []
        return out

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
        self._sticks = sticks

    def offboard_setpoint(self, t_us: int, setpoint: Setpoint) -> CommandResult:
        """A position beyond the fence's breach line is clamped to the nearest point inside
        (a stream is not refused item by item); the first of a run of them says so."""
        if setpoint.pos_ned_m is not None:
            pos = np.asarray(setpoint.pos_ned_m, dtype=float)
            fence = fence_of(self._fcfg)
            clamped = fence.clamped(pos) if fence.refusal(pos) else pos
            outside = not np.array_equal(clamped, pos, equal_nan=True)
            if outside and not self._offboard_clamped:
                self._event(int(t_us), Severity.WARNING, "OFFBOARD target outside arena, clamped")
            self._offboard_clamped = outside
            if outside:
                setpoint = replace(setpoint, pos_ned_m=clamped)
        why = self._offboard.push(int(t_us), setpoint)
        return ACCEPTED if why is None else _denied(why)

    # ------------------------------------------------------------------ commands
    def arm(self, t_us: int, force: bool = False) -> CommandResult:
        t_us = self._now(t_us)
        if self._armed:
            return ACCEPTED
        if self._nav is None:
            return _denied("PREARM: no estimate")
        if self._mode not in ARMABLE_MODES:
            return _denied(f"PREARM: arming not allowed in {self._mode.name}")
        if not force:
            failures = self._prearm_checks()
            if failures:
                return _denied(failures[0])
        self._armed = True
        self._terminated = False
        self._fs_applied = None
        self._fs_shown = ""
        self._ground_since_t_us = t_us
        self._touchdown_t_us = None
        self._cruise_mps = None
        if not self._home_explicit:
            self._home_ned_m = np.array(self._nav.pos_ned_m, dtype=float)
        self._land.reset()
        self._fs.reset()
        self._setpoint = _IDLE
        self._enter_mode(t_us, self._mode)
        self._event(t_us, Severity.INFO, "Armed" + (" (forced)" if force else ""))
        return ACCEPTED

    def _disarm(self, t_us: int, text: str) -> None:
        self._armed = False
        self._home_explicit = False
        self._touchdown_t_us = None
        self._maneuver = None
        self._paused_mode = None
        self._setpoint = _IDLE
        self._fs.reset()
        if not self._terminated:
            self._fs_applied = None
            self._fs_active = []
        self._fs_shown = "terminate" if self._terminated else ""
        if self._mode not in ARMABLE_MODES:
            self._mode = FlightMode.HOLD  # so the next arming needs no mode change
        self._event(t_us, Severity.CRITICAL if self._terminated else Severity.INFO, text)

    def disarm(self, t_us: int, force: bool = False) -> CommandResult:
        t_us = self._now(t_us)
        if not self._armed:
            return ACCEPTED
        if not force and not self._land.landed:
            return _denied("Disarm refused: in air")
        self._disarm(t_us, "Disarmed" + (" (forced)" if force else ""))
        return ACCEPTED

    def set_mode(self, t_us: int, mode: FlightMode) -> CommandResult:
        t_us = self._now(t_us)
        if mode is FlightMode.FLOCK:
            # The flock mode of a later issue plugs in here: its guidance becomes one more branch
            # of _guidance() and its entry check one more rule below.
            return _denied("flock mode not available")
        if mode is self._mode:
            return ACCEPTED
        if self._nav is None:
            return CommandResult(RESULT_TEMPORARILY_REJECTED, "no estimate yet")
        if self._armed:
            blocked = self._failsafe_blocks(mode)
            if blocked:
                return _denied(blocked)
            if mode in POSITION_MODES and mode is not FlightMode.LAND:
                why = self._position_problem()
                if why:
                    return _denied(f"{mode.name} refused: {why}")
        if mode is FlightMode.MISSION:
            # Resume at the current item; a finished mission starts again from the first.
            seq = self._mission.current_seq if self._mission else 0
            return self.mission_start(t_us, seq if 0 <= seq < len(self._mission_items) else 0)
        if mode is FlightMode.OFFBOARD and not self._offboard.fresh_for_entry(
            t_us, self._p["COM_OF_RATE_MIN"]
        ):
            return _denied("OFFBOARD refused: no setpoint stream")
        if not self._armed and mode in (
            FlightMode.TAKEOFF,
            FlightMode.LAND,
            FlightMode.RETURN,
            FlightMode.OFFBOARD,
        ):
            return _denied(f"{mode.name} refused: not armed")
        if (
            self._armed
            and mode in (FlightMode.MANUAL, FlightMode.STABILIZED)
            and self._manual_age_s(t_us) > self._fcfg.manual_loss_s
        ):
            return _denied(f"{mode.name} refused: no manual input")
        if self._armed:
            self._fs_shown = ""
            self._enter_mode(t_us, mode)
        else:
            self._mode = mode
            self._event(t_us, Severity.INFO, f"Mode {mode.name}")
        return ACCEPTED

    def takeoff(self, t_us: int, alt_m: float) -> CommandResult:
        t_us = self._now(t_us)
        if not self._armed:
            return _denied("Takeoff refused: not armed")
        if math.isnan(alt_m):
            alt_m = self._gcfg.takeoff_alt_m  # MAVLink: NaN altitude = the default
        if why := self._position_problem():
            return _denied(f"Takeoff refused: {why}")
        # The highest takeoff height keeps the vehicle below the fence's breach line.
        home_alt_m = -float(self._home_ned_m[2])
        alt_max_m = self._fcfg.fence_alt_m - self._fcfg.fence_margin_m - home_alt_m
        if not (math.isfinite(alt_m) and 0.0 < alt_m < alt_max_m):
            return _denied(f"Takeoff refused: altitude {alt_m:g} m")
        blocked = self._failsafe_blocks(FlightMode.TAKEOFF)
        if blocked:
            return _denied(blocked)
        self._fs_shown = ""
        self._enter_mode(t_us, FlightMode.TAKEOFF, alt_m=float(alt_m))
        return ACCEPTED

    def land(self, t_us: int) -> CommandResult:
        t_us = self._now(t_us)
        if not self._armed:
            return _denied("Land refused: not armed")
        if self._mode is not FlightMode.LAND:
            self._fs_shown = ""
            self._enter_mode(t_us, FlightMode.LAND)
        return ACCEPTED

    def return_to_launch(self, t_us: int) -> CommandResult:
        return self.set_mode(t_us, FlightMode.RETURN)

    def mission_start(self, t_us: int, first: int = 0) -> CommandResult:
        t_us = self._now(t_us)
        if not self._mission_items or self._mission is None:
            return _denied("Mission refused: no mission")
        if not 0 <= first < len(self._mission_items):
            return _denied(f"Mission refused: no item {first}")
        if not self._armed:
            return _denied("Mission refused: not armed")
        if why := self._position_problem():
            return _denied(f"Mission refused: {why}")
        blocked = self._failsafe_blocks(FlightMode.MISSION)
        if blocked:
            return _denied(blocked)
        self._mission = MissionRunner(self._mission_items)
        self._mission.current_seq = first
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
        self._mission_items = list(items)
        self._mission = MissionRunner(self._mission_items) if items else None
        if self._mode is FlightMode.MISSION and self._armed and self._t_us is not None:
            if self._mission is None:
                self._enter_mode(self._t_us, FlightMode.HOLD)
            else:
                self._enter_mode(self._t_us, FlightMode.MISSION)
        return ACCEPTED

    def set_mission_current(self, t_us: int, seq: int) -> CommandResult:
        t_us = self._now(t_us)
        if self._mission is None or not 0 <= seq < len(self._mission_items):
            return _denied(f"No mission item {seq}")
        self._mission.current_seq = seq
        if self._mode is FlightMode.MISSION and self._armed:
            self._enter_mode(t_us, FlightMode.MISSION)
        return ACCEPTED

    def reposition(self, t_us: int, pos_ned_m: np.ndarray, yaw_rad: float | None) -> CommandResult:
        t_us = self._now(t_us)
        if not self._armed or self._land.landed:
            return _denied("Reposition refused: not flying")
        if why := self._position_problem():
            return _denied(f"Reposition refused: {why}")
        target = np.array(pos_ned_m, dtype=float).reshape(-1)
        if target.shape != (3,) or np.any(np.isinf(target)):
            return _denied("Reposition refused: bad position")
        here = self._setpoint_pos()
        target = np.where(np.isnan(target), here, target)  # NaN: keep that coordinate
        if fence_breach(target, self._fcfg):
            return _denied("Reposition refused: outside arena")
        if yaw_rad is not None and not math.isfinite(yaw_rad):
            return _denied("Reposition refused: bad yaw")
        blocked = self._failsafe_blocks(FlightMode.HOLD)
        if blocked:
            return _denied(blocked)
        self._fs_shown = ""
        self._enter_mode(t_us, FlightMode.HOLD)
        self._maneuver = GoTo(
            here, target, leg_limits(self._gcfg, self._cruise_mps), self._gcfg.acceptance_m
        )
        if yaw_rad is not None:
            self._yaw.set_target(yaw_rad)
        return ACCEPTED

    def change_speed(self, t_us: int, speed_mps: float) -> CommandResult:
        if speed_mps == -1.0:
            return ACCEPTED  # MAVLink: -1 = no change
        if not (math.isfinite(speed_mps) and 0.0 < speed_mps <= self._gcfg.speed_max_mps):
            return _denied(f"Speed {speed_mps:g} m/s refused")
        self._cruise_mps = float(speed_mps)
        limits = leg_limits(self._gcfg, self._cruise_mps)
        if isinstance(self._maneuver, GoTo):
            self._maneuver.leg.set_limits(limits)
        elif isinstance(self._maneuver, Return):
            self._maneuver.set_cruise(self._cruise_mps)
        if self._mission is not None:
            self._mission.set_cruise(self._cruise_mps)
        return ACCEPTED

    def condition_yaw(self, t_us: int, yaw_rad: float, relative: bool) -> CommandResult:
        if not math.isfinite(yaw_rad):
            return _denied("Yaw refused: not finite")
        if not self._armed or self._mode not in AUTO_MODES:
            return _denied("Yaw refused: needs an auto mode")
        self._yaw.set_target(self._yaw.yaw_rad + yaw_rad if relative else yaw_rad)
        return ACCEPTED

    def set_home(self, t_us: int, pos_ned_m: np.ndarray | None) -> CommandResult:
        t_us = self._now(t_us)
        if pos_ned_m is None:
            if self._nav is None:
                return CommandResult(RESULT_TEMPORARILY_REJECTED, "no estimate yet")
            home = np.array(self._nav.pos_ned_m, dtype=float)
        else:
            home = np.array(pos_ned_m, dtype=float).reshape(-1)
        if home.shape != (3,) or not np.all(np.isfinite(home)):
            return _denied("Home refused: bad position")
        if fence_breach(home, self._fcfg):
            return _denied("Home refused: outside arena")
        self._home_ned_m = home
        self._home_explicit = True
        self._event(t_us, Severity.INFO, "Home set")
        return ACCEPTED

    def pause_continue(self, t_us: int, pause: bool) -> CommandResult:
        t_us = self._now(t_us)
        if not self._armed:
            return _denied("Pause refused: not armed")
        if pause:
            if self._mode not in (
                FlightMode.MISSION,
                FlightMode.RETURN,
                FlightMode.LAND,
                FlightMode.TAKEOFF,
            ):
                return (
                    ACCEPTED
                    if self._mode is FlightMode.HOLD
                    else _denied("Pause refused: not in an auto mode")
                )
            paused = self._mode
            self._enter_mode(t_us, FlightMode.HOLD)
            self._paused_mode = paused
            return ACCEPTED
        if self._mode is not FlightMode.HOLD or self._paused_mode is None:
            return _denied("Continue refused: nothing paused")
        if why := self._position_problem():
            return _denied(f"Continue refused: {why}")
        if self._paused_mode is FlightMode.MISSION and self._mission and self._mission.finished:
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
            self._event(t_us, Severity.CRITICAL, "Failsafe: flight termination")
            if self._armed:
                self._disarm(t_us, "Motors off: terminated")
        return ACCEPTED

    # ------------------------------------------------------------------ extras for the runtime
    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    def alt_above_home_m(self) -> float:
        """Height of the last estimate above home (m, up); NaN before the first step."""
        if self._nav is None:
            return math.nan
        return alt_above_home_m(np.asarray(self._nav.pos_ned_m), self._home_ned_m)
