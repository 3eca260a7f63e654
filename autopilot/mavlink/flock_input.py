"""MAV_CMD_US_FLOCK_OFFSET's params -> the typed FlockOffset the commander validates and keeps.

Decoding refuses what has no meaning on the wire (a reference or yaw policy the dialect does not
define, a leader that is no system id); whether the offset can be flown is the commander's.
"""

from __future__ import annotations

import enum
import math
from typing import TypeVar

import numpy as np

from autopilot.commander_api import FlockOffset, FlockReference, FlockYawPolicy

SYSID_MAX = 250
_E = TypeVar("_E", bound=enum.IntEnum)


def _member(kind: type[_E], value: float, what: str) -> _E:
    """The member of an integer enum a float param names; ValueError for anything else."""
    if math.isfinite(value) and value == int(value):
        try:
            return kind(int(value))
        except ValueError:
            pass
    raise ValueError(f"flock {what} {value:g} unknown")


def flock_offset_from_params(params: tuple[float, ...]) -> FlockOffset:
    """param1..7 (reference, leader sysid, yaw policy, yaw deg, north, east, down m) ->
    FlockOffset; ValueError when one cannot be decoded."""
    ref, leader, policy, yaw_deg, north, east, down = params
    reference = _member(FlockReference, ref, "reference")
    leader_sysid = 0  # param2 names a leader only for the LEADER reference
    if reference is FlockReference.LEADER:
        if not (1 <= leader <= SYSID_MAX and leader == int(leader)):
            raise ValueError(f"flock leader {leader:g} is not a system id")
        leader_sysid = int(leader)
    yaw_policy = _member(FlockYawPolicy, policy, "yaw policy")
    offset = np.array([north, east, down], dtype=float)
    return FlockOffset(reference, leader_sysid, yaw_policy, math.radians(yaw_deg), offset)
