"""The interface between the MAVLink endpoint and the commander (modes, guidance, failsafes).

The endpoint (autopilot/mavlink/) turns MAVLink into these calls and these results back into
COMMAND_ACK, STATUSTEXT and telemetry; the commander (autopilot/commander/) decides. Neither
knows the other's internals: every flight input (sticks, offboard setpoints, neighbour reports,
the flock offset, a reboot request) reaches the commander as a typed value through this API, and
the endpoint keeps no flight state. Positions are arena NED metres, times t_us of the
autopilot's clock.

It lives beside the commander package rather than in it: the failsafes and guidance use its
types, and a module of the package would load the whole commander with them.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from autopilot.guidance.avoidance_status import FlockOutput, SeparationStatus
from autopilot.guidance.neighbors import NeighborFrame, NeighborTable
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode

# MAV_RESULT values (common.xml), repeated here so the core needs no MAVLink import.
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4
RESULT_IN_PROGRESS = 5


@dataclass(frozen=True, slots=True)
class CommandResult:
    """result: a MAV_RESULT value; text: why, sent as STATUSTEXT when not accepted."""

    result: int
    text: str = ""

    @property
    def accepted(self) -> bool:
        return self.result in (RESULT_ACCEPTED, RESULT_IN_PROGRESS)


ACCEPTED = CommandResult(RESULT_ACCEPTED)


class Severity(enum.IntEnum):
    """MAV_SEVERITY values."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


@dataclass(frozen=True, slots=True)
class Event:
    """Something a person should hear of (STATUSTEXT) and the flight log keeps."""

    t_us: int
    severity: Severity
    text: str  # at most 50 characters fit one STATUSTEXT


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE values."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item, already in arena NED.

    command: MAV_CMD_* value (NAV_WAYPOINT 16, NAV_LOITER_UNLIM 17, NAV_LOITER_TIME 19,
        NAV_RETURN_TO_LAUNCH 20, NAV_LAND 21, NAV_TAKEOFF 22, NAV_DELAY 93, DO_CHANGE_SPEED 178,
        DO_JUMP 177).
    pos_ned_m: shape (3,), or None where the item has no position (or lat/lon 0: "here").
    params: param1..param4 as MAVLink gives them (hold time s, acceptance radius m, ...).
    """

    seq: int
    command: int
    pos_ned_m: np.ndarray | None
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, float("nan"))
    autocontinue: bool = True


@dataclass(frozen=True, slots=True)
class ManualInput:
    """MANUAL_CONTROL sticks normalised to -1..1 (throttle 0..1)."""

    t_us: int
    pitch: float
    roll: float
    throttle: float
    yaw: float


class FlockReference(enum.IntEnum):
    """US_FLOCK_REFERENCE values: what a flock offset is measured from."""

    CENTROID = 0
    LEADER = 1


class FlockYawPolicy(enum.IntEnum):
    """US_FLOCK_YAW_POLICY values: how a flocking vehicle chooses its heading."""

    HOLD = 0
    VELOCITY = 1
    FIXED = 2
    REFERENCE = 3


@dataclass(frozen=True, slots=True)
class FlockOffset:
    """MAV_CMD_US_FLOCK_OFFSET as typed values. leader_sysid: the leader's system id for the
    LEADER reference, 0 for the centroid; yaw_rad: the heading for the FIXED policy (NaN: not
    given); offset_ned_m: shape (3,), arena NED, from the reference."""

    reference: FlockReference
    leader_sysid: int
    yaw_policy: FlockYawPolicy
    yaw_rad: float
    offset_ned_m: np.ndarray


class RebootRequest(enum.IntEnum):
    """PREFLIGHT_REBOOT_SHUTDOWN param1 for the autopilot: what the process shell should do."""

    NONE = 0
    REBOOT = 1
    SHUTDOWN = 2


@dataclass(frozen=True, slots=True)
class CommanderStatus:
    """Everything telemetry reports of the commander, at one instant."""

    mode: FlightMode
    armed: bool
    landed: LandedState
    home_ned_m: np.ndarray
    mission_current: int  # seq of the active mission item, -1 for none
    mission_count: int
    failsafe: str = ""  # name of the active failsafe, "" when none
    prearm_ok: bool = False
    prearm_failures: tuple[str, ...] = ()
    setpoint: Setpoint | None = None
    terminated: bool = False
    events: tuple[Event, ...] = field(default=())
    flock_offset: FlockOffset | None = None  # the last accepted one, None before any
    reboot_requested: RebootRequest = RebootRequest.NONE
    separation: SeparationStatus | None = None  # what the separation core did in the last step
    flock: FlockOutput | None = None  # FLOCK's last step, None in other modes
    flock_lost_frames: int = 0  # relay neighbour frames missed (since FLOCK was entered, in it)


class CommanderApi(Protocol):
    """What the endpoint may ask of the commander. Every command returns at once."""

    def step(self, nav: NavState, battery_voltage_v: float, t_us: int | None = None) -> Setpoint:
        """Advance modes, guidance and failsafes; the setpoint for the controller
        (Setpoint(idle=True) when disarmed). t_us: the loop's clock (the HAL frame's time; None:
        nav.t_us), against which an estimate that stops advancing is stale."""

    def status(self) -> CommanderStatus: ...

    @property
    def reboot_requested(self) -> RebootRequest:
        """status().reboot_requested, without building the whole status (the process loop asks
        at every wake-up)."""

    def take_events(self) -> list[Event]:
        """Events since the last call, oldest first (STATUSTEXT, flight log)."""

    def take_reached(self) -> list[int]:
        """Mission item seqs reached since the last call (MISSION_ITEM_REACHED)."""

    # --- link and input freshness (failsafes)
    def gcs_heartbeat(self, t_us: int) -> None: ...
    def manual_input(self, sticks: ManualInput) -> None: ...
    def offboard_setpoint(self, t_us: int, setpoint: Setpoint) -> CommandResult:
        """A SET_POSITION_TARGET_* already converted to arena NED; refused when non-finite."""

    def neighbor_reports(self, frame: NeighborFrame) -> None:
        """One US_NEIGHBOR_LIST, decoded (invalid reports are counted and skipped)."""

    @property
    def neighbors(self) -> NeighborTable:
        """The other vehicles as last reported (read it; the commander keeps it)."""

    # --- commands (COMMAND_LONG / COMMAND_INT / SET_MODE)
    def arm(self, t_us: int, force: bool = False) -> CommandResult: ...
    def disarm(self, t_us: int, force: bool = False) -> CommandResult: ...
    def set_mode(self, t_us: int, mode: FlightMode) -> CommandResult: ...
    def takeoff(self, t_us: int, alt_m: float) -> CommandResult:
        """alt_m above home (positive up)."""

    def land(self, t_us: int) -> CommandResult: ...
    def return_to_launch(self, t_us: int) -> CommandResult: ...
    def mission_start(self, t_us: int, first: int = 0) -> CommandResult: ...
    def set_mission(self, items: list[MissionItem]) -> CommandResult:
        """Replace the mission (a complete, validated upload only)."""

    def set_mission_current(self, t_us: int, seq: int) -> CommandResult: ...
    def reposition(
        self, t_us: int, pos_ned_m: np.ndarray, yaw_rad: float | None
    ) -> CommandResult: ...
    def change_speed(self, t_us: int, speed_mps: float) -> CommandResult: ...
    def condition_yaw(self, t_us: int, yaw_rad: float, relative: bool) -> CommandResult: ...
    def set_home(self, t_us: int, pos_ned_m: np.ndarray | None) -> CommandResult:
        """None: here."""

    def pause_continue(self, t_us: int, pause: bool) -> CommandResult: ...
    def terminate(self, t_us: int) -> CommandResult:
        """DO_FLIGHTTERMINATION: motors off now, whatever the mode."""

    def set_flock_offset(self, t_us: int, offset: FlockOffset) -> CommandResult:
        """MAV_CMD_US_FLOCK_OFFSET: kept for the flock mode (CommanderStatus.flock_offset)."""

    def request_reboot(self, t_us: int, request: RebootRequest) -> CommandResult:
        """PREFLIGHT_REBOOT_SHUTDOWN: refused while armed; the shell reads
        CommanderStatus.reboot_requested and acts on it."""
