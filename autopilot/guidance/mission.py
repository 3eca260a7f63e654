"""Mission execution: walks a validated list of commander_api.MissionItem in arena NED.

Supported items (MAV_CMD values): NAV_WAYPOINT (param1 hold s, param2 acceptance radius m, 0 =
NAV_ACC_RAD, param4 yaw deg; NaN = the MIS_YAW_MODE policy: keep the heading or face the leg),
NAV_LOITER_UNLIM, NAV_LOITER_TIME (param1 s), NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF
(altitude from the item's z, or MIS_TAKEOFF_ALT when it has no position), NAV_DELAY (param1 s),
DO_CHANGE_SPEED (param2 m/s, -1 = unchanged), DO_JUMP (param1 target seq, param2 repeat count:
the jump is taken that many times, -1 = forever), DO_LAND_START (a marker: where the landing
sequence begins; MAV_CMD_DO_LAND_START jumps there, flying the mission passes it).

Positions: an item without a position means "here" (the current setpoint). Reached items are
reported when the vehicle is within the acceptance radius (waypoints, loiters, takeoff), when a
delay has elapsed, at touchdown (land, return), and for DO items when carried out (a DO_JUMP
when it is passed with its repeats used up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.commander_api import MissionItem
from autopilot.guidance.maneuvers import GoTo, Hold, Land, Maneuver, Return, Track, leg_limits
from autopilot.guidance.params import GUIDANCE_PARAMS, GuidanceConfig
from autopilot.nav_state import NavState

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_DELAY = 93
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_LAND_START = 189

NAV_COMMANDS = frozenset(
    {
        NAV_WAYPOINT,
        NAV_LOITER_UNLIM,
        NAV_LOITER_TIME,
        NAV_RETURN_TO_LAUNCH,
        NAV_LAND,
        NAV_TAKEOFF,
        NAV_DELAY,
    }
)
DO_COMMANDS = frozenset({DO_JUMP, DO_CHANGE_SPEED, DO_LAND_START})
SUPPORTED_COMMANDS = NAV_COMMANDS | DO_COMMANDS


def validate_mission(items: Sequence[MissionItem]) -> str | None:
    """Why the mission cannot be flown (a short text), or None when it is fine."""
    for i, item in enumerate(items):
        if item.seq != i:
            return f"item {i}: seq {item.seq}, expected {i}"
        if item.command not in SUPPORTED_COMMANDS:
            return f"item {i}: command {item.command} unsupported"
        if item.pos_ned_m is not None:
            pos = np.asarray(item.pos_ned_m, dtype=float)
            if pos.shape != (3,) or not np.all(np.isfinite(pos)):
                return f"item {i}: position not finite NED (3,)"
        p1, p2 = item.params[0], item.params[1]
        if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_DELAY) and not (
            math.isfinite(p1) and p1 >= 0.0
        ):
            return f"item {i}: time {p1} must be >= 0 s"
        if item.command == NAV_WAYPOINT and not (math.isfinite(p2) and p2 >= 0.0):
            return f"item {i}: acceptance radius {p2} must be >= 0"
        if item.command == DO_CHANGE_SPEED and not (math.isfinite(p2) and (p2 > 0 or p2 == -1)):
            return f"item {i}: speed {p2} must be > 0 or -1"
        if item.command == DO_JUMP:
            target = int(p1)
            if p1 != target or not 0 <= target < len(items) or target == i:
                return f"item {i}: jump target {p1} invalid"
            if not (p2 == int(p2) and p2 >= -1):
                return f"item {i}: jump repeat {p2} invalid"
            # A backward jump must pass a nav item, or the loop would spin without flying.
            if target < i and not any(it.command in NAV_COMMANDS for it in items[target:i]):
                return f"item {i}: jump loop without nav item"
    return None


class MissionRunner:
    """Executes one mission. Pure: step() with dt_s and the nav state; no clock of its own."""

    def __init__(self, items: Sequence[MissionItem]) -> None:
        why = validate_mission(items)
        if why is not None:
            raise ValueError(f"invalid mission: {why}")
        self.items: tuple[MissionItem, ...] = tuple(items)
        # The active item; len(items) once the mission is finished (MAVLink's convention).
        self.current_seq = -1 if not items else 0
        self.finished = not items
        self.cruise_mps: float | None = None  # DO_CHANGE_SPEED override
        self.yaw_target_rad: float | None = None  # set when an item asks for a heading
        self._jumps_done: dict[int, int] = {}
        self._reached: list[int] = []
        self._maneuver: Maneuver | None = None
        self._wait_s = 0.0  # hold / loiter / delay left after arrival
        self._arrived = False
        self._sp_ned_m = np.zeros(3)
        self._cfg = GuidanceConfig.from_params(GUIDANCE_PARAMS.defaults())  # until start()
        self._home_ned_m = np.zeros(3)
        self._implicit_takeoff = False

    @property
    def count(self) -> int:
        return len(self.items)

    @property
    def phase(self) -> str:
        return "" if self._maneuver is None else self._maneuver.name

    def take_reached(self) -> list[int]:
        out, self._reached = self._reached, []
        return out

    def start(
        self,
        seq: int,
        nav: NavState,
        start_ned_m: np.ndarray,
        home_ned_m: np.ndarray,
        cfg: GuidanceConfig,
        on_ground: bool,
    ) -> None:
        """Begin (or resume) at item seq from the setpoint start_ned_m. On the ground and the item
        is no takeoff: climb to MIS_TAKEOFF_ALT first, as PX4 does."""
        if not 0 <= seq < len(self.items):
            raise ValueError(f"mission item {seq} out of range 0..{len(self.items) - 1}")
        self._cfg = cfg
        self._home_ned_m = np.array(home_ned_m, dtype=float)
        self._sp_ned_m = np.array(start_ned_m, dtype=float)
        self.finished = False
        self.current_seq = seq
        self._enter(seq, nav)
        item = self.items[self.current_seq] if not self.finished else None
        if on_ground and item is not None and item.command not in (NAV_TAKEOFF, NAV_LAND):
            end = self._sp_ned_m.copy()
            end[2] = min(end[2], self._home_ned_m[2] - cfg.takeoff_alt_m)
            self._maneuver = GoTo(self._sp_ned_m, end, leg_limits(cfg), cfg.acceptance_m)
            self._implicit_takeoff = True
        else:
            self._implicit_takeoff = False

    def set_cruise(self, cruise_mps: float) -> None:
        self.cruise_mps = cruise_mps
        if isinstance(self._maneuver, GoTo):
            self._maneuver.leg.set_limits(leg_limits(self._cfg, cruise_mps))
        elif isinstance(self._maneuver, Return):
            self._maneuver.set_cruise(cruise_mps)

    def _enter(self, seq: int, nav: NavState) -> None:
        """Make seq current, executing DO items on the way, until a nav item or the end."""
        cfg = self._cfg
        for _ in range(4 * len(self.items) + 4):
            if seq >= len(self.items):
                # Past the end: current == count is MAVLink's "mission finished" (MISSION_CURRENT,
                # MAVSDK's progress current == total).
                self.finished = True
                self.current_seq = len(self.items)
                self._maneuver = Hold(self._sp_ned_m)
                return
            item = self.items[seq]
            p1, p2, _, p4 = item.params
            # DO items are "reached" when carried out, as PX4 reports them: MAVSDK counts a
            # mission finished only once the last item, often a DO_CHANGE_SPEED, is reached.
            if item.command in (DO_CHANGE_SPEED, DO_LAND_START):
                if item.command == DO_CHANGE_SPEED and p2 > 0:
                    self.cruise_mps = p2
                self._reached.append(item.seq)
                seq += 1
                continue
            if item.command == DO_JUMP:
                done = self._jumps_done.get(seq, 0)
                if p2 < 0 or done < p2:
                    self._jumps_done[seq] = done + 1
                    seq = int(p1)
                else:
                    self._reached.append(item.seq)  # passed: its repeats are used up
                    seq += 1
                continue
            break
        else:  # pragma: no cover - validate_mission rules this out
            raise RuntimeError("mission DO items loop without a nav item")
        self.current_seq = seq
        self._arrived = False
        self._wait_s = 0.0
        limits = leg_limits(cfg, self.cruise_mps)
        here = self._sp_ned_m
        target = here if item.pos_ned_m is None else np.asarray(item.pos_ned_m, dtype=float)
        if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LOITER_UNLIM):
            acc = p2 if item.command == NAV_WAYPOINT and p2 > 0 else cfg.acceptance_m
            self._maneuver = GoTo(here, target, limits, acc)
            self._wait_s = p1 if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME) else math.inf
            leg_xy = target[:2] - here[:2]
            if item.command == NAV_WAYPOINT and math.isfinite(p4):
                self.yaw_target_rad = math.radians(p4)
            elif cfg.face_leg and float(np.hypot(*leg_xy)) > acc:
                self.yaw_target_rad = math.atan2(leg_xy[1], leg_xy[0])
        elif item.command == NAV_TAKEOFF:
            z = self._home_ned_m[2] - cfg.takeoff_alt_m if item.pos_ned_m is None else target[2]
            self._maneuver = GoTo(here, np.array([here[0], here[1], z]), limits, cfg.acceptance_m)
        elif item.command == NAV_DELAY:
            self._maneuver = Hold(here)
            self._arrived = True
            self._wait_s = p1
        elif item.command == NAV_LAND:
            if item.pos_ned_m is None:
                self._maneuver = Land(here, here, self._home_ned_m, cfg)
            else:
                # Fly over the landing point at the present height first, then descend.
                over = np.array([target[0], target[1], here[2]])
                self._maneuver = GoTo(here, over, limits, cfg.acceptance_m)
        elif item.command == NAV_RETURN_TO_LAUNCH:
            self._maneuver = Return(here, self._home_ned_m, cfg, self.cruise_mps)

    def notify_landed(self) -> None:
        """Touchdown: completes a NAV_LAND or NAV_RETURN_TO_LAUNCH item (and the mission, as the
        vehicle will disarm)."""
        if self.finished or not self.items:
            return
        item = self.items[self.current_seq]
        if item.command in (NAV_LAND, NAV_RETURN_TO_LAUNCH) and isinstance(
            self._maneuver, Land | Return
        ):
            self._reached.append(item.seq)
            self.finished = True
            self.current_seq = len(self.items)

    @property
    def landing(self) -> bool:
        """The current item is descending to touch down."""
        return isinstance(self._maneuver, Land) or (
            isinstance(self._maneuver, Return) and self._maneuver.phase == "land"
        )

    def step(self, dt_s: float, nav: NavState) -> Track:
        if self._maneuver is None:
            raise RuntimeError("mission not started")
        if self._implicit_takeoff and self._maneuver.arrived(nav):
            self._implicit_takeoff = False
            assert isinstance(self._maneuver, GoTo)
            self._sp_ned_m = self._maneuver.end_ned_m.copy()
            self._enter(self.current_seq, nav)
        elif not self.finished and not self._implicit_takeoff:
            self._advance(dt_s, nav)
        track = self._maneuver.step(dt_s, nav)
        if np.all(np.isfinite(track.pos_ned_m)):
            self._sp_ned_m = track.pos_ned_m.copy()
        return track

    def _advance(self, dt_s: float, nav: NavState) -> None:
        assert self._maneuver is not None
        item = self.items[self.current_seq]
        if item.command == NAV_LAND and isinstance(self._maneuver, GoTo):
            if self._maneuver.arrived(nav):
                end = self._maneuver.end_ned_m
                self._maneuver = Land(end, end, self._home_ned_m, self._cfg)
            return
        if item.command in (NAV_LAND, NAV_RETURN_TO_LAUNCH):
            return  # completes at touchdown (notify_landed)
        if not self._arrived:
            if not self._maneuver.arrived(nav):
                return
            self._arrived = True
            if item.command != NAV_DELAY:
                self._reached.append(item.seq)
            if isinstance(self._maneuver, GoTo):
                self._sp_ned_m = self._maneuver.end_ned_m.copy()
                self._maneuver = Hold(self._sp_ned_m)
        self._wait_s -= dt_s
        if self._wait_s > 1e-9 or not item.autocontinue:
            return
        if item.command == NAV_DELAY:
            self._reached.append(item.seq)
        self._enter(self.current_seq + 1, nav)
