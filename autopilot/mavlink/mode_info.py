"""How our flight modes present themselves to ground stations: the AVAILABLE_MODES list that
QGroundControl's generic plugin reads, and the ArduCopter mode numbers MAVProxy sends for our
identity (docs/interop.md, "Identity").

Every mode identity is listed (flightcore.modes: names, numbers, standard modes), FLOCK included;
the properties come from the modes' flags in the registry, and a mode without a mode file is
listed as not user-selectable (set_mode refuses it).
"""

from __future__ import annotations

from autopilot.commander.registry import MODES, ModeRegistry
from dialect import mavlink
from flightcore.modes import FlightMode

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


def mode_properties(mode: FlightMode, modes: ModeRegistry = MODES) -> int:
    """MAV_MODE_PROPERTY bits of one mode."""
    if mode not in modes:
        return mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    flags = modes.flags(mode)
    bits = mavlink.MAV_MODE_PROPERTY_ADVANCED if flags.advanced else 0
    if not flags.user_selectable:
        bits |= mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    return bits
