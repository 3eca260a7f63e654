"""What the flock mode (a later issue) needs from the link: the commanded offset
(MAV_CMD_US_FLOCK_OFFSET), kept here validated until that mode reads it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dialect import mavlink

MAX_OFFSET_M = 20.0  # beyond the 12 m arena's diameter: surely a unit mistake


@dataclass(frozen=True, slots=True)
class FlockOffset:
    """reference: US_FLOCK_REFERENCE; leader_sysid: 0 for the centroid; yaw_policy:
    US_FLOCK_YAW_POLICY; yaw_rad: for the FIXED policy; offset_ned_m: shape (3,), arena NED."""

    reference: int
    leader_sysid: int
    yaw_policy: int
    yaw_rad: float
    offset_ned_m: np.ndarray


def flock_offset_from_params(params: tuple[float, ...]) -> FlockOffset:
    """MAV_CMD_US_FLOCK_OFFSET param1..7 -> FlockOffset (ValueError when refused)."""
    ref, leader, policy, yaw_deg, north, east, down = params
    if ref not in (mavlink.US_FLOCK_REFERENCE_CENTROID, mavlink.US_FLOCK_REFERENCE_LEADER):
        raise ValueError(f"flock reference {ref:g} unknown")
    if ref == mavlink.US_FLOCK_REFERENCE_LEADER:
        if not (1 <= leader <= 250 and leader == int(leader)):
            raise ValueError(f"flock leader {leader:g} is not a system id")
    else:
        leader = 0.0
    if policy not in (0.0, 1.0, 2.0, 3.0):
        raise ValueError(f"flock yaw policy {policy:g} unknown")
    if policy == mavlink.US_FLOCK_YAW_POLICY_FIXED and not (
        math.isfinite(yaw_deg) and -180.0 <= yaw_deg <= 360.0
    ):
        raise ValueError(f"flock yaw {yaw_deg:g} deg refused")
    offset = np.array([north, east, down], dtype=float)
    if not np.all(np.isfinite(offset)) or np.linalg.norm(offset) > MAX_OFFSET_M:
        raise ValueError(f"flock offset {offset} m refused (at most {MAX_OFFSET_M:g} m)")
    yaw = math.remainder(math.radians(yaw_deg), 2 * math.pi) if math.isfinite(yaw_deg) else 0.0
    return FlockOffset(int(ref), int(leader), int(policy), yaw, offset)
