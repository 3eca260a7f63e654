"""The commanded flock offset (MAV_CMD_US_FLOCK_OFFSET): what may be flown, kept until the flock
mode reads it. The endpoint decodes the command into a FlockOffset (known reference and yaw
policy, a leader system id); this says whether it can be flown and normalises its heading."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from autopilot.commander_api import FlockOffset, FlockYawPolicy

MAX_OFFSET_M = 20.0  # beyond the 12 m arena's diameter: surely a unit mistake


def flock_offset_problem(offset: FlockOffset) -> str | None:
    """Why an offset cannot be flown (short text), or None."""
    yaw = offset.yaw_rad
    if offset.yaw_policy is FlockYawPolicy.FIXED and not (
        math.isfinite(yaw) and -math.pi <= yaw <= 2.0 * math.pi
    ):
        return f"flock yaw {math.degrees(yaw):g} deg refused"
    vec = np.asarray(offset.offset_ned_m, dtype=float)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or np.linalg.norm(vec) > MAX_OFFSET_M:
        return f"flock offset {vec} m refused (at most {MAX_OFFSET_M:g} m)"
    return None


def normalised(offset: FlockOffset) -> FlockOffset:
    """The offset as kept: heading wrapped to -pi..pi (0 when not given), a copy of the vector."""
    yaw = math.remainder(offset.yaw_rad, 2.0 * math.pi) if math.isfinite(offset.yaw_rad) else 0.0
    vec = np.array(offset.offset_ned_m, dtype=float)
    return dataclasses.replace(offset, yaw_rad=yaw, offset_ned_m=vec)
