"""How our flight modes present themselves to ground stations: the AVAILABLE_MODES list that
QGroundControl's generic plugin reads.

Every mode identity is listed (flightcore.modes: names, numbers, standard modes), FLOCK included;
the properties come from the modes' flags in the registry, and a mode without a mode file is
listed as not user-selectable (set_mode refuses it).
"""

from __future__ import annotations

from autopilot.commander.registry import MODES, ModeRegistry
from dialect import mavlink
from flightcore.modes import FlightMode

AVAILABLE_MODES: tuple[FlightMode, ...] = tuple(FlightMode)


def mode_properties(mode: FlightMode, modes: ModeRegistry = MODES) -> int:
    """MAV_MODE_PROPERTY bits of one mode."""
    if mode not in modes:
        return mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    flags = modes.flags(mode)
    bits = mavlink.MAV_MODE_PROPERTY_ADVANCED if flags.advanced else 0
    if not flags.user_selectable:
        bits |= mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    return bits
