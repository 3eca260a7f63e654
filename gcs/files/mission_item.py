"""Mission items as files and the mission protocol both see them.

Positions are floats in the item's frame: global frames carry latitude and longitude in degrees
and altitude in metres (above home for *_RELATIVE_ALT, above mean sea level for GLOBAL); local
frames carry north/east/down (or the frame's axes) in metres. Conversion to MISSION_ITEM_INT's
integers happens in `to_int_fields` / `from_int_fields`, nowhere else.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from dialect import mavlink
from gcs import mavlink_units as mu

GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
LOCAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_ENU,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)
KNOWN_FRAMES = GLOBAL_FRAMES | LOCAL_FRAMES | {mavlink.MAV_FRAME_MISSION}


@dataclass(frozen=True)
class MissionItem:
    """One mission item. params: (param1..param4, x, y, z) — x, y, z as described above."""

    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]
    autocontinue: bool = True
    current: bool = False

    def __post_init__(self) -> None:
        if len(self.params) != 7:
            raise ValueError(f"a mission item has 7 params, got {len(self.params)}")
        if self.command not in mavlink.enums["MAV_CMD"]:
            raise ValueError(f"unknown MAV_CMD {self.command}")
        if self.frame not in KNOWN_FRAMES:
            raise ValueError(f"unsupported MAV_FRAME {self.frame}")

    @property
    def command_name(self) -> str:
        return mavlink.enums["MAV_CMD"][self.command].name

    def to_int_fields(self) -> tuple[int, int, float]:
        """(x, y, z) as MISSION_ITEM_INT carries them: 1e7 deg, 1e4 m, or the raw value."""
        x, y, z = self.params[4], self.params[5], self.params[6]
        conv: Callable[[float], int]
        if self.frame in GLOBAL_FRAMES:
            conv = mu.dege7_from_deg
        elif self.frame in LOCAL_FRAMES:
            conv = mu.local_int_from_m
        else:
            conv = round
        # NaN ("keep current") has no integer form; MAVLink tools send 0 there.
        xi = 0 if math.isnan(x) else conv(x)
        yi = 0 if math.isnan(y) else conv(y)
        return xi, yi, z

    @staticmethod
    def from_int_fields(
        command: int,
        frame: int,
        p1_4: tuple[float, float, float, float],
        x: int,
        y: int,
        z: float,
        autocontinue: bool = True,
        current: bool = False,
    ) -> MissionItem:
        if frame in GLOBAL_FRAMES:
            xf, yf = mu.deg_from_dege7(x), mu.deg_from_dege7(y)
        elif frame in LOCAL_FRAMES:
            xf, yf = mu.m_from_local_int(x), mu.m_from_local_int(y)
        else:
            xf, yf = float(x), float(y)
        return MissionItem(command, frame, (*p1_4, xf, yf, float(z)), autocontinue, current)

    def same_as(self, other: MissionItem, tol_deg: float = 2e-7, tol_m: float = 1e-3) -> bool:
        """Equal within what the int wire format keeps (1e-7 deg, 1e-4 m); NaN equals NaN."""
        if (self.command, self.frame, self.autocontinue) != (
            other.command,
            other.frame,
            other.autocontinue,
        ):
            return False
        for i, (a, b) in enumerate(zip(self.params, other.params, strict=True)):
            if math.isnan(a) and math.isnan(b):
                continue
            if i in (4, 5) and self.frame in GLOBAL_FRAMES:
                tol = tol_deg
            else:
                tol = tol_m * max(1.0, abs(a))  # float32 params keep ~7 significant digits
            if not abs(a - b) <= tol:
                return False
        return True


@dataclass
class Mission:
    """A mission: its items in upload order, and the planned home (lat_deg, lon_deg, alt_m) if
    the file gives one. `home_in_items`: the items start with the home at seq 0 (QGC WPL files),
    uploaded as it stands, as ArduPilot-style tools do."""

    items: list[MissionItem] = field(default_factory=list)
    home: tuple[float, float, float] | None = None
    home_in_items: bool = False
    cruise_speed_mps: float | None = None
    hover_speed_mps: float | None = None


_ABSOLUTE_GLOBAL = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})


def mission_from_items(items: list[MissionItem]) -> Mission:
    """A downloaded item list as a Mission. A NAV_WAYPOINT in an absolute global frame at seq 0
    is the home that ArduPilot-style tools put there (the vehicle keeps it as sent): it becomes
    the mission's home, so a .plan gets it as plannedHomePosition and a .waypoints file as line 2.
    """
    first = items[0] if items else None
    if (
        first is not None
        and first.command == mavlink.MAV_CMD_NAV_WAYPOINT
        and (first.frame in _ABSOLUTE_GLOBAL)
    ):
        return Mission(items=list(items), home=first.params[4:7], home_in_items=True)
    return Mission(items=list(items))
