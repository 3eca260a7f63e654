"""Flight modes and their MAVLink identity.

custom_mode uses PX4's layout (main_mode << 16 | sub_mode << 24), which MAVSDK decodes for a generic
autopilot (docs/mavlink_contract.md). FLOCK is ours: main mode 6 (OFFBOARD family) would confuse
MAVSDK's offboard plugin, so it takes a main mode PX4 does not use.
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

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return cls.from_main_sub(main, sub)

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> FlightMode:
        for mode in cls:
            m, s = mode.value
            # AUTO without a sub mode (or READY) means hold, as in PX4.
            if m == main and (
                s == sub
                or (
                    m == PX4_MAIN_AUTO
                    and sub in (0, PX4_SUB_AUTO_READY)
                    and mode is FlightMode.HOLD
                )
            ):
                return mode
        raise ValueError(f"no flight mode with main mode {main}, sub mode {sub}")

    @classmethod
    def from_name(cls, name: str) -> FlightMode:
        try:
            return cls[name.upper()]
        except KeyError:
            raise ValueError(
                f"no flight mode {name!r}; known: {', '.join(m.name for m in cls)}"
            ) from None
