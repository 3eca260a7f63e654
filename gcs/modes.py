"""Flight-mode names as the GCS shows and sends them: a thin use of flightcore.modes.

The identities (names, PX4-layout custom_mode numbers) are the shared layer's; the GCS adds only
how it reads numbers it does not know (``UNKNOWN(main,sub)``) rather than refusing them.
"""

from __future__ import annotations

from flightcore.modes import FlightMode

MODE_NAMES: tuple[str, ...] = tuple(m.name for m in FlightMode)


def custom_mode_from_name(name: str) -> int:
    """custom_mode number for a mode name (case-insensitive); ValueError for unknown names."""
    return FlightMode.from_name(name).custom_mode


def mode_name_from_custom_mode(custom_mode: int) -> str:
    """Mode name for a custom_mode number; ``UNKNOWN(main,sub)`` when no mode has it.

    AUTO with no sub mode or READY reads as HOLD, as PX4 treats it.
    """
    try:
        return FlightMode.from_custom_mode(custom_mode).name
    except ValueError:
        return f"UNKNOWN({(custom_mode >> 16) & 0xFF},{(custom_mode >> 24) & 0xFF})"
