"""The interface between the MAVLink endpoint and the commander (modes, guidance, failsafes).

The endpoint (autopilot/mavlink/) turns MAVLink into these calls and these results back into
COMMAND_ACK, STATUSTEXT and telemetry; the commander (autopilot/commander.py) decides. Neither
knows the other's internals. Positions are arena NED metres, times t_us of the autopilot's clock.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from autopilot.modes import FlightMode
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint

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


class CommanderApi(Protocol):
    """What the endpoint may ask of the commander. Every command returns at once."""

    def step(self, nav: NavState, battery_voltage_v: float, t_us: int | None = None) -> Setpoint:
        """Advance modes, guidance and failsafes; the setpoint for the controller
        (Setpoint(idle=True) when disarmed). t_us: the loop's clock (the HAL frame's time; None:
        nav.t_us), against which an estimate that stops advancing is stale."""

    def status(self) -> CommanderStatus: ...

    def take_events(self) -> list[Event]:
        """Events since the last call, oldest first (STATUSTEXT, flight log)."""

    def take_reached(self) -> list[int]:
        """Mission item seqs reached since the last call (MISSION_ITEM_REACHED)."""

    # --- link and input freshness (failsafes)
    def gcs_heartbeat(self, t_us: int) -> None: ...
    def manual_input(self, sticks: ManualInput) -> None: ...
    def offboard_setpoint(self, t_us: int, setpoint: Setpoint) -> CommandResult:
        """A SET_POSITION_TARGET_* already converted to arena NED; refused when non-finite."""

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
