"""Flight-mode identities: names, MAVLink custom_mode numbers, standard modes and display names.

What every side needs to name a mode: the vehicle (which modes it flies is
autopilot/commander/registry.py), the ground station and the tools. custom_mode uses PX4's layout
(main_mode << 16 | sub_mode << 24), which MAVSDK decodes for a generic autopilot
(docs/mavlink_contract.md). FLOCK is ours: main mode 6 (OFFBOARD family) would confuse MAVSDK's
offboard plugin, so it takes a main mode PX4 does not use.
"""

from __future__ import annotations

import enum

PX4_MAIN_MANUAL = 1
PX4_MAIN_ALTCTL = 2
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_ACRO = 5
PX4_MAIN_OFFBOARD = 6
PX4_MAIN_STABILIZED = 7
US_MAIN_FLOCK = 12  # PX4 uses 1..11

PX4_SUB_AUTO_READY = 1
PX4_SUB_AUTO_TAKEOFF = 2
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_MISSION = 4
PX4_SUB_AUTO_RTL = 5
PX4_SUB_AUTO_LAND = 6

# MAV_STANDARD_MODE values (development.xml), repeated so that this layer needs no dialect; a
# contract test holds them to the dialect's.
STANDARD_MODE_NON_STANDARD = 0
STANDARD_MODE_POSITION_HOLD = 1
STANDARD_MODE_ALTITUDE_HOLD = 4
STANDARD_MODE_SAFE_RECOVERY = 5
STANDARD_MODE_MISSION = 6
STANDARD_MODE_LAND = 7
STANDARD_MODE_TAKEOFF = 8


class FlightMode(enum.Enum):
    """value = (main_mode, sub_mode) in PX4's layout."""

    MANUAL = (PX4_MAIN_MANUAL, 0)
    STABILIZED = (PX4_MAIN_STABILIZED, 0)
    ALTCTL = (PX4_MAIN_ALTCTL, 0)
    POSCTL = (PX4_MAIN_POSCTL, 0)
    TAKEOFF = (PX4_MAIN_AUTO, PX4_SUB_AUTO_TAKEOFF)
    HOLD = (PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)
    MISSION = (PX4_MAIN_AUTO, PX4_SUB_AUTO_MISSION)
    RETURN = (PX4_MAIN_AUTO, PX4_SUB_AUTO_RTL)
    LAND = (PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND)
    OFFBOARD = (PX4_MAIN_OFFBOARD, 0)
    FLOCK = (US_MAIN_FLOCK, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return main << 16 | sub << 24

    @property
    def display_name(self) -> str:
        """The name a ground station shows (AVAILABLE_MODES.mode_name)."""
        return DISPLAY_NAMES[self]

    @property
    def standard_mode(self) -> int:
        """MAV_STANDARD_MODE of this mode (STANDARD_MODE_NON_STANDARD when none fits)."""
        return _STANDARD_OF.get(self, STANDARD_MODE_NON_STANDARD)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return cls.from_main_sub(main, sub)

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> FlightMode:
        # AUTO without a sub mode (or READY) means hold, as in PX4.
        if main == PX4_MAIN_AUTO and sub in (0, PX4_SUB_AUTO_READY):
            return cls.HOLD
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        raise ValueError(f"no flight mode with main mode {main}, sub mode {sub}")

    @classmethod
    def from_name(cls, name: str) -> FlightMode:
        """The mode of a name (any case, surrounding blanks ignored); ValueError naming the known
        ones."""
        try:
            return cls[name.strip().upper()]
        except KeyError:
            known = ", ".join(m.name for m in cls)
            raise ValueError(f"unknown mode {name!r}; known modes: {known}") from None


DISPLAY_NAMES: dict[FlightMode, str] = {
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
    STANDARD_MODE_POSITION_HOLD: FlightMode.HOLD,
    STANDARD_MODE_ALTITUDE_HOLD: FlightMode.ALTCTL,
    STANDARD_MODE_SAFE_RECOVERY: FlightMode.RETURN,
    STANDARD_MODE_MISSION: FlightMode.MISSION,
    STANDARD_MODE_LAND: FlightMode.LAND,
    STANDARD_MODE_TAKEOFF: FlightMode.TAKEOFF,
}
_STANDARD_OF = {mode: std for std, mode in STANDARD_MODES.items()}
