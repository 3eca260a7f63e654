"""How our flight modes present themselves to ground stations: names, MAV_STANDARD_MODE, and the
AVAILABLE_MODES list (every mode, FLOCK included) that QGroundControl's generic plugin reads."""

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


def standard_mode(mode: FlightMode) -> int:
    """MAV_STANDARD_MODE of one of ours (NON_STANDARD when none fits)."""
    return _STANDARD_OF.get(mode, mavlink.MAV_STANDARD_MODE_NON_STANDARD)


def mode_properties(mode: FlightMode) -> int:
    return _PROPERTIES.get(mode, 0)
