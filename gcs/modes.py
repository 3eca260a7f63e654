"""Flight-mode names and their custom_mode numbers, as the vehicle's MAVLink contract states them.

custom_mode uses PX4's layout, ``main_mode << 16 | sub_mode << 24``. The GCS holds its own copy
of the table (it never imports the autopilot); the contract in docs/mavlink_contract.md is the
authority both sides follow.
"""

from __future__ import annotations

# name -> (main_mode, sub_mode)
MODE_MAIN_SUB: dict[str, tuple[int, int]] = {
    "MANUAL": (1, 0),
    "STABILIZED": (7, 0),
    "ALTCTL": (2, 0),
    "POSCTL": (3, 0),
    "TAKEOFF": (4, 2),
    "HOLD": (4, 3),
    "MISSION": (4, 4),
    "RETURN": (4, 5),
    "LAND": (4, 6),
    "OFFBOARD": (6, 0),
    "FLOCK": (12, 0),
}
MODE_NAMES: tuple[str, ...] = tuple(MODE_MAIN_SUB)

_AUTO_MAIN = 4
_AUTO_SUB_READY = 1


def custom_mode_from_name(name: str) -> int:
    """custom_mode number for a mode name (case-insensitive); ValueError for unknown names."""
    key = name.strip().upper()
    if key not in MODE_MAIN_SUB:
        raise ValueError(f"unknown mode {name!r}; known modes: {', '.join(MODE_NAMES)}")
    main, sub = MODE_MAIN_SUB[key]
    return main << 16 | sub << 24


def mode_name_from_custom_mode(custom_mode: int) -> str:
    """Mode name for a custom_mode number; ``UNKNOWN(main,sub)`` when it is not in the table.

    AUTO with no sub mode or READY reads as HOLD, as PX4 treats it.
    """
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    if main == _AUTO_MAIN and sub in (0, _AUTO_SUB_READY):
        return "HOLD"
    for name, main_sub in MODE_MAIN_SUB.items():
        if main_sub == (main, sub):
            return name
    return f"UNKNOWN({main},{sub})"
