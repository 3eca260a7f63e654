"""How our flight modes present themselves to ground stations: names, MAV_STANDARD_MODE, the
AVAILABLE_MODES list (every mode, FLOCK included) that QGroundControl's generic plugin reads, and
the ArduCopter mode numbers MAVProxy sends for our identity (docs/interop.md, "Identity")."""

from __future__ import annotations

from autopilot.modes import FlightMode
from dialect import mavlink

MODE_NAMES: dict[FlightMode, str] = {
    FlightMode.MANUAL: "Manual",
    FlightMode.STABILIZED: "Stabilized",
    FlightMode.ALTCTL: "Altitude",
    FlightMode.POSCTL: "Position",
    FlightMode.TAKEOFF: "Takeoff",
    FlightMode.HOLD: "Hold",
    FlightMode.MISSION: "Mission",
    FlightMode.RETURN: "Return",
    FlightMode.LAND: "Land",
    FlightMode.OFFBOARD: "Offboard",
    FlightMode.FLOCK: "Flock",
}

# Each standard mode names one of ours (MAV_CMD_DO_SET_STANDARD_MODE must be unambiguous). Hold is
# the position hold of a mocap vehicle; Return is the standard "safe recovery".
STANDARD_MODES: dict[int, FlightMode] = {
    mavlink.MAV_STANDARD_MODE_POSITION_HOLD: FlightMode.HOLD,
    mavlink.MAV_STANDARD_MODE_ALTITUDE_HOLD: FlightMode.ALTCTL,
    mavlink.MAV_STANDARD_MODE_SAFE_RECOVERY: FlightMode.RETURN,
    mavlink.MAV_STANDARD_MODE_MISSION: FlightMode.MISSION,
    mavlink.MAV_STANDARD_MODE_LAND: FlightMode.LAND,
    mavlink.MAV_STANDARD_MODE_TAKEOFF: FlightMode.TAKEOFF,
}
_STANDARD_OF = {mode: std for std, mode in STANDARD_MODES.items()}

# Modes a pilot should not pick from a menu: offboard needs a setpoint stream first.
MODE_PROPERTY_ADVANCED = 1
MODE_PROPERTY_NOT_USER_SELECTABLE = 2
_PROPERTIES: dict[FlightMode, int] = {
    FlightMode.OFFBOARD: MODE_PROPERTY_NOT_USER_SELECTABLE,
    FlightMode.MANUAL: MODE_PROPERTY_ADVANCED,
}

AVAILABLE_MODES: tuple[FlightMode, ...] = tuple(FlightMode)


# pymavlink's ArduCopter table (mavutil.mode_mapping_acm), which MAVProxy's `mode NAME` (and
# pymavlink's set_mode_apm) use for a generic autopilot of MAV_TYPE_COAXIAL, and the mode of ours
# each name asks for. GUIDED is a hold that takes goto targets (PX4's and QGC's "guided" is Hold);
# LOITER and BRAKE hold too; POSHOLD is the stick position mode. Names without a counterpart are
# refused, never mapped to something else.
ARDUCOPTER_MODES: dict[int, tuple[str, FlightMode | None]] = {
    0: ("STABILIZE", FlightMode.STABILIZED),
    1: ("ACRO", None),
    2: ("ALT_HOLD", FlightMode.ALTCTL),
    3: ("AUTO", FlightMode.MISSION),
    4: ("GUIDED", FlightMode.HOLD),
    5: ("LOITER", FlightMode.HOLD),
    6: ("RTL", FlightMode.RETURN),
    7: ("CIRCLE", None),
    9: ("LAND", FlightMode.LAND),
    16: ("POSHOLD", FlightMode.POSCTL),
    17: ("BRAKE", FlightMode.HOLD),
    21: ("SMART_RTL", FlightMode.RETURN),
}


def arducopter_mode(number: int) -> FlightMode:
    """Our mode for an ArduCopter mode number; ValueError (with the name) when we have none."""
    name, mode = ARDUCOPTER_MODES.get(number, (str(number), None))
    if mode is None:
        raise ValueError(f"ArduCopter mode {name} not available")
    return mode


def standard_mode(mode: FlightMode) -> int:
    """MAV_STANDARD_MODE of one of ours (NON_STANDARD when none fits)."""
    return _STANDARD_OF.get(mode, mavlink.MAV_STANDARD_MODE_NON_STANDARD)


def mode_properties(mode: FlightMode) -> int:
    return _PROPERTIES.get(mode, 0)
