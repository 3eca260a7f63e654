"""COMMAND_LONG / COMMAND_INT -> commander calls -> CommandResult (then COMMAND_ACK).

Every command addressed to us gets an answer; anything not in the contract's list is
UNSUPPORTED. Parameters arrive as MAVLink defines them (degrees, 1e7 degrees in COMMAND_INT,
metres) and leave here in arena NED and radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from autopilot.commander_api import (
    ACCEPTED,
    RESULT_DENIED,
    RESULT_FAILED,
    RESULT_UNSUPPORTED,
    CommanderApi,
    CommandResult,
    LandedState,
    RebootRequest,
)
from autopilot.mavlink import mode_info, units
from autopilot.mavlink.flock_input import flock_offset_from_params
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from flightcore.modes import STANDARD_MODES, FlightMode

if TYPE_CHECKING:
    from collections.abc import Hashable

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: arm/disarm whatever the checks say
CUSTOM_MODE_MIN = 65536  # DO_SET_MODE param2 at or above this is a whole custom_mode


def denied(text: str) -> CommandResult:
    return CommandResult(RESULT_DENIED, text)


UNSUPPORTED = CommandResult(RESULT_UNSUPPORTED)


@dataclass(frozen=True, slots=True)
class Command:
    """One command, LONG or INT. params: param1..param7 as floats (for COMMAND_INT param5/6 are
    x/y as the raw integers, param7 z); frame: COMMAND_INT's frame, None for COMMAND_LONG."""

    command: int
    params: tuple[float, ...]
    frame: int | None
    source: tuple[int, int]

    @classmethod
    def from_long(cls, msg: Any) -> Command:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return cls(
            msg.command,
            tuple(float(v) for v in p),
            None,
            (msg.get_srcSystem(), msg.get_srcComponent()),
        )

    @classmethod
    def from_int(cls, msg: Any) -> Command:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        return cls(
            msg.command,
            tuple(float(v) for v in p),
            msg.frame,
            (msg.get_srcSystem(), msg.get_srcComponent()),
        )

    def __post_init__(self) -> None:
        if len(self.params) != 7:
            raise ValueError(f"a command has 7 params, got {len(self.params)}")

    def same_as(self, other: Command) -> bool:
        """The same command from the same sender, NaN params included (NaN != NaN)."""
        return (self.command, self.frame, self.source) == (
            other.command,
            other.frame,
            other.source,
        ) and all(
            a == b or (math.isnan(a) and math.isnan(b))
            for a, b in zip(self.params, other.params, strict=True)
        )

    def i(self, index: int, default: int) -> int:
        """param<index> as an integer; default when it is NaN or infinite (MAVLink lets any
        unused param be NaN, and MAVSDK sends NaN in every one it does not use)."""
        v = self.params[index - 1]
        return int(v) if math.isfinite(v) else default

    def p(self, i: int) -> float:
        return self.params[i - 1]


class CommandContext(Protocol):
    """What command handling needs from the endpoint."""

    commander: CommanderApi
    origin: GeodeticOrigin

    def now_us(self) -> int: ...
    def position_ned_m(self) -> np.ndarray: ...
    def yaw_rad(self) -> float: ...
    def home_alt_m(self) -> float: ...
    def request_message(self, msg_id: int, param2: float, peer: Hashable) -> CommandResult: ...
    def set_message_interval(self, msg_id: int, interval_us: float) -> CommandResult: ...
    def send_message_interval(self, msg_id: int, peer: Hashable) -> CommandResult: ...
    def takeoff_default_alt_m(self) -> float: ...
    def mission_seq_offset(self) -> int: ...
    def landing_sequence_seq(self) -> int | None: ...
    def default_speed_mps(self) -> float: ...
    def note_intended_mode(self, mode: FlightMode) -> None: ...


def location_ned(ctx: CommandContext, cmd: Command) -> tuple[np.ndarray | None, str]:
    """param5..7 as a position in arena NED. Missing components (NaN lat/lon or alt: "keep
    current", as MAVLink says) come from the vehicle's estimate. COMMAND_LONG altitudes are AMSL
    (GLOBAL), COMMAND_INT ones follow its frame; local frames give metres directly."""
    here = ctx.position_ned_m()
    x, y, z = cmd.p(5), cmd.p(6), cmd.p(7)
    if any(math.isinf(v) for v in (x, y, z)):
        return None, "location not finite"  # NaN is "not given"; infinity is an error
    frame = mavlink.MAV_FRAME_GLOBAL if cmd.frame is None else cmd.frame
    if frame in (mavlink.MAV_FRAME_LOCAL_NED,):
        pos = np.array([x, y, z])
        pos = np.where(np.isnan(pos), here, pos)
        return pos, ""
    relative = frame in (
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    )
    if frame not in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT) and not relative:
        return None, f"frame {frame} not supported"
    here_lat, here_lon, here_alt = ctx.origin.to_geodetic(here)
    if cmd.frame is None:
        lat = here_lat if math.isnan(x) else x
        lon = here_lon if math.isnan(y) else y
    else:
        # COMMAND_INT x/y are int32 1e7 deg; 0 and INT32_MAX mean "not given".
        lat = units.deg_from_deg_e7(int(x)) if x not in (0, units.INT32_MAX) else here_lat
        lon = units.deg_from_deg_e7(int(y)) if y not in (0, units.INT32_MAX) else here_lon
    alt = here_alt if math.isnan(z) else (z + ctx.home_alt_m() if relative else z)
    try:
        return ctx.origin.to_ned(lat, lon, alt), ""
    except ValueError as exc:
        return None, str(exc)


def mode_from_do_set_mode(cmd: Command, airborne: bool) -> FlightMode:
    """The mode a DO_SET_MODE asks for (ValueError: none of ours).

    param2 >= 65536 is a whole custom_mode (QGC, MAVProxy's `mode 393216`). A smaller one is a
    mode number in one of two layouts, told apart by param1, the base mode: MAVSDK (and
    pymavlink's PX4 path) fill it truly, with SAFETY_ARMED while armed, and send PX4's main mode
    with the sub mode in param3; MAVProxy's `mode NAME` sends ArduCopter's number with the bare
    CUSTOM_MODE_ENABLED flag. In the air the vehicle is armed, so a bare base mode is
    ArduCopter's layout there. On the ground the two coincide: PX4's reading first (the
    contract; MAVSDK may start offboard before arming), ArduCopter's where PX4 names no mode of
    ours (STABILIZE 0, LOITER 5, LAND 9, POSHOLD 16)."""
    main = cmd.p(2)
    if not math.isfinite(main) or main < 0:
        raise ValueError(f"custom mode {main} refused")
    if main >= CUSTOM_MODE_MIN:
        return FlightMode.from_custom_mode(int(main))
    sub = cmd.i(3, 0)
    bare = cmd.i(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) == (
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    )
    if bare and sub == 0 and airborne:
        return mode_info.arducopter_mode(int(main))
    try:
        return FlightMode.from_main_sub(int(main), sub)
    except ValueError:
        if bare and sub == 0 and int(main) in mode_info.ARDUCOPTER_MODES:
            return mode_info.arducopter_mode(int(main))
        raise


def handle(ctx: CommandContext, cmd: Command, peer: Hashable) -> CommandResult:
    """Carry out one command; the result for its COMMAND_ACK."""
    c, t, com = cmd.command, ctx.now_us(), ctx.commander
    if c == mavlink.MAV_CMD_REQUEST_MESSAGE:
        return ctx.request_message(cmd.i(1, -1), cmd.p(2), peer)
    if c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return ctx.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0.0, peer)
    if c == mavlink.MAV_CMD_GET_HOME_POSITION:
        # Deprecated for REQUEST_MESSAGE, but MAVProxy sends it on every connect.
        return ctx.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0.0, peer)
    if c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
        return ctx.set_message_interval(cmd.i(1, -1), cmd.p(2))
    if c == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
        return ctx.send_message_interval(cmd.i(1, -1), peer)
    if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
        force = cmd.i(2, 0) == FORCE_MAGIC
        if cmd.p(1) == 1.0:
            return com.arm(t, force)
        if cmd.p(1) == 0.0:
            return com.disarm(t, force)
        return denied(f"arm param1 {cmd.p(1):g} is neither 0 nor 1")
    if c == mavlink.MAV_CMD_DO_SET_MODE:
        # A base mode not given (NaN) is taken as custom: custom modes are all we have.
        base = cmd.i(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        if not base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return denied("only custom modes can be set")
        airborne = com.status().landed in (
            LandedState.IN_AIR,
            LandedState.TAKEOFF,
            LandedState.LANDING,
        )
        try:
            mode = mode_from_do_set_mode(cmd, airborne)
        except ValueError as exc:
            return denied(str(exc))
        ctx.note_intended_mode(mode)
        return com.set_mode(t, mode)
    if c == mavlink.MAV_CMD_DO_SET_STANDARD_MODE:
        std = STANDARD_MODES.get(cmd.i(1, -1))
        if std is None:
            return denied(f"standard mode {cmd.p(1):g} not available")
        ctx.note_intended_mode(std)
        return com.set_mode(t, std)
    if c == mavlink.MAV_CMD_NAV_TAKEOFF:
        alt = cmd.p(7)
        if cmd.frame not in (
            None,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ) and math.isfinite(alt):
            alt -= ctx.home_alt_m()  # an absolute altitude from COMMAND_INT GLOBAL frames
        if not math.isfinite(alt):
            alt = ctx.takeoff_default_alt_m()
        if not math.isfinite(alt) or not 0.0 < alt <= 100.0:
            return denied(f"takeoff altitude {alt:g} m refused")
        return com.takeoff(t, alt)
    if c == mavlink.MAV_CMD_NAV_LAND:
        return com.land(t)
    if c == mavlink.MAV_CMD_DO_LAND_START:
        # MAVProxy's `land`: fly the mission's landing sequence (from its DO_LAND_START item),
        # or, with none loaded, land where we are.
        start = ctx.landing_sequence_seq()
        return com.land(t) if start is None else com.mission_start(t, start)
    if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return com.return_to_launch(t)
    if c == mavlink.MAV_CMD_MISSION_START:
        first = cmd.p(1)
        offset = ctx.mission_seq_offset()
        first_seq = int(first) - offset if math.isfinite(first) and first >= offset else 0
        return com.mission_start(t, first_seq)
    if c == mavlink.MAV_CMD_DO_REPOSITION:
        pos, why = location_ned(ctx, cmd)
        if pos is None:
            return denied(why)
        yaw = cmd.p(4)
        return com.reposition(t, pos, math.radians(yaw) if math.isfinite(yaw) else None)
    if c == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        speed = cmd.p(2)
        if speed == -1.0:
            return ACCEPTED  # "no change"
        if speed == -2.0:
            speed = ctx.default_speed_mps()  # "back to the default"
            if not math.isfinite(speed):
                return denied("no default speed known")
        if not math.isfinite(speed) or not 0.0 < speed <= 20.0:
            return denied(f"speed {speed:g} m/s refused")
        return com.change_speed(t, speed)
    if c == mavlink.MAV_CMD_CONDITION_YAW:
        angle, direction, relative = cmd.p(1), cmd.p(3), cmd.p(4) != 0.0
        if not math.isfinite(angle):
            return denied("yaw angle not finite")
        yaw = math.radians(angle)
        if relative and direction == -1.0:
            yaw = -yaw
        return com.condition_yaw(t, yaw, relative)
    if c == mavlink.MAV_CMD_DO_SET_HOME:
        if cmd.p(1) == 1.0:
            return com.set_home(t, None)
        pos, why = location_ned(ctx, cmd)
        return denied(why) if pos is None else com.set_home(t, pos)
    if c == mavlink.MAV_CMD_DO_PAUSE_CONTINUE:
        if cmd.p(1) not in (0.0, 1.0):
            return denied("pause/continue param1 must be 0 or 1")
        return com.pause_continue(t, cmd.p(1) == 0.0)
    if c == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
        seq = cmd.p(1)
        offset = ctx.mission_seq_offset()
        if not math.isfinite(seq) or seq < offset:
            return denied(f"mission item {seq:g} refused")
        return com.set_mission_current(t, int(seq) - offset)
    if c == mavlink.MAV_CMD_DO_FLIGHTTERMINATION:
        if cmd.p(1) < 0.5:
            return denied("flight termination cannot be undone")
        return com.terminate(t)
    if c == mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
        what = cmd.p(1)  # for the autopilot; the other params name other components
        if what == 0.0:
            return ACCEPTED  # "do nothing for the autopilot"
        if what not in (1.0, 2.0):
            return UNSUPPORTED
        return com.request_reboot(t, RebootRequest(int(what)))
    if c == mavlink.MAV_CMD_US_FLOCK_OFFSET:
        try:
            flock = flock_offset_from_params(cmd.params)
        except ValueError as exc:
            return denied(str(exc))
        return com.set_flock_offset(t, flock)
    return UNSUPPORTED


def failed(text: str) -> CommandResult:
    return CommandResult(RESULT_FAILED, text)
