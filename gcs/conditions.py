"""Conditions a script waits for (`ultraswarm gcs wait ...`), as predicates on VehicleState.

armed | disarmed | landed | in-air | mission-complete | heartbeat
armable              the vehicle's SYS_STATUS says its prearm checks pass
mode NAME            e.g. mode HOLD
altitude ALT_M       at or above ALT_M metres above the arena floor (-down)
position N E D [R]   within R metres (default 0.3) of an arena NED point
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from dialect import mavlink
from gcs.modes import MODE_NAMES
from gcs.vehicle_state import VehicleState

Predicate = Callable[[VehicleState], bool]
CONDITION_NAMES = (
    "armable",
    "armed",
    "disarmed",
    "landed",
    "in-air",
    "mission-complete",
    "heartbeat",
    "mode",
    "altitude",
    "position",
)


def _floats(args: Sequence[str], n_min: int, n_max: int, what: str) -> list[float]:
    if not n_min <= len(args) <= n_max:
        raise ValueError(f"{what}: expected {n_min}..{n_max} numbers, got {len(args)}")
    try:
        values = [float(a) for a in args]
    except ValueError as exc:
        raise ValueError(f"{what}: {exc}") from exc
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what}: values must be finite")
    return values


def parse_condition(words: Sequence[str]) -> tuple[Predicate, str]:
    """(predicate, description) for a condition given as words; ValueError if malformed."""
    if not words:
        raise ValueError(f"wait needs a condition: {', '.join(CONDITION_NAMES)}")
    name, args = words[0].lower(), list(words[1:])
    simple: dict[str, Predicate] = {
        "armable": lambda s: bool(s.sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK),
        "armed": lambda s: s.armed,
        "disarmed": lambda s: not s.armed,
        "landed": lambda s: s.landed_state == "ON_GROUND",
        "in-air": lambda s: s.landed_state == "IN_AIR",
        "mission-complete": lambda s: s.mission_complete,
        "heartbeat": lambda s: s.last_heartbeat_s is not None,
    }
    if name in simple:
        if args:
            raise ValueError(f"{name} takes no arguments")
        return simple[name], name
    if name == "mode":
        if len(args) != 1 or args[0].upper() not in MODE_NAMES:
            raise ValueError(f"mode needs one of: {', '.join(MODE_NAMES)}")
        want = args[0].upper()
        return (lambda s: s.mode_name == want), f"mode {want}"
    if name == "altitude":
        (alt_m,) = _floats(args, 1, 1, "altitude ALT_M")

        def high_enough(s: VehicleState) -> bool:
            return s.pos_ned_m is not None and -s.pos_ned_m[2] >= alt_m

        return high_enough, f"altitude >= {alt_m:g} m"
    if name == "position":
        values = _floats(args, 3, 4, "position N E D [RADIUS_M]")
        target = values[:3]
        radius_m = values[3] if len(values) == 4 else 0.3
        if radius_m <= 0:
            raise ValueError("position radius must be positive")

        def near(s: VehicleState) -> bool:
            return s.pos_ned_m is not None and math.dist(s.pos_ned_m, target) <= radius_m

        return near, f"within {radius_m:g} m of {target}"
    raise ValueError(f"unknown condition {words[0]!r}; known: {', '.join(CONDITION_NAMES)}")
