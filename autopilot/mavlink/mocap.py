"""External navigation input: ATT_POS_MOCAP, VISION_POSITION_ESTIMATE, ODOMETRY -> pose fixes.

Poses arrive between HAL frames (in SITL the relay sends them just before the frame of their
time), so they are parsed at once but given to the estimator inside the next `Vehicle.step`, after
its prediction, with their own timestamps when those are plausible on the vehicle clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dialect import mavlink
from flightcore.finite import all_finite
from flightcore.rotation import quat_from_euler

# The tracking relay's system id (docs/architecture.md §5, docs/mavlink_contract.md "Identity").
MOCAP_RELAY_SYSID = 251

# ODOMETRY frames we take as the arena's NED frame. 14 (MOCAP_NED) and 16 (VISION_NED) are
# "reserved" in today's common.xml but MAVSDK's Mocap plugin still sends 14.
FRAME_MOCAP_NED = 14
FRAME_VISION_NED = 16
ODOMETRY_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    FRAME_MOCAP_NED,
    FRAME_VISION_NED,
    mavlink.MAV_FRAME_LOCAL_FRD,
)
MAX_POSITION_M = 1000.0
# A stamp older than this (or in the future) is not in our timebase (e.g. a tool's Unix time).
MAX_STAMP_AGE_US = 500_000


class MocapError(ValueError):
    """A pose message refused (non-finite, unnormalisable, wrong frame)."""


@dataclass(frozen=True, slots=True)
class PoseFix:
    """One external pose. stamp_us: the sender's time_usec (0 = none), arrival_us: the vehicle
    clock when it arrived. pos_ned_m shape (3,); q_ned_frd shape (4,), unit, scalar first."""

    stamp_us: int
    arrival_us: int
    pos_ned_m: np.ndarray
    q_ned_frd: np.ndarray

    def fusion_time_us(self, frame_t_us: int) -> int:
        """When to fuse it, given the HAL frame time it is fused at."""
        if frame_t_us - MAX_STAMP_AGE_US <= self.stamp_us <= frame_t_us:
            return self.stamp_us
        return min(max(self.arrival_us, 0), frame_t_us)


def _fix(stamp_us: int, arrival_us: int, pos: Any, q: Any) -> PoseFix:
    p = np.array(pos, dtype=float)
    quat = np.array(q, dtype=float)
    if not (all_finite(p) and all_finite(quat)):
        raise MocapError("pose is not finite")
    # Scalar math on the few components (every pose, ~100 Hz): np.abs(...).any() and
    # np.linalg.norm cost more than the arithmetic; the norm sums in np.linalg.norm's order.
    if any(abs(c) > MAX_POSITION_M for c in p.tolist()):
        raise MocapError(f"pose position {p} m is outside any arena")
    if p.shape != (3,) or quat.shape != (4,):
        raise MocapError(f"pose of shapes {p.shape}, {quat.shape}: expected (3,) and (4,)")
    w, x, y, z = quat.tolist()
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not 0.5 < norm < 1.5:
        raise MocapError(f"pose quaternion norm {norm:.3f} is not a rotation")
    return PoseFix(int(stamp_us), int(arrival_us), p, quat / norm)


def pose_from_message(msg: Any, arrival_us: int) -> PoseFix:
    """ATT_POS_MOCAP, VISION_POSITION_ESTIMATE or ODOMETRY -> PoseFix (MocapError if refused)."""
    kind = msg.get_type()
    if kind == "ATT_POS_MOCAP":
        return _fix(msg.time_usec, arrival_us, (msg.x, msg.y, msg.z), msg.q)
    if kind == "VISION_POSITION_ESTIMATE":
        q = quat_from_euler(msg.roll, msg.pitch, msg.yaw)
        return _fix(msg.usec, arrival_us, (msg.x, msg.y, msg.z), q)
    if kind == "ODOMETRY":
        if msg.estimator_type == mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT:
            # Another autopilot's own estimate (routed to us in a swarm), not a measurement.
            raise MocapError("ODOMETRY from an autopilot's estimator is not external navigation")
        if msg.frame_id not in ODOMETRY_FRAMES:
            raise MocapError(f"ODOMETRY frame {msg.frame_id} is not an arena frame")
        return _fix(msg.time_usec, arrival_us, (msg.x, msg.y, msg.z), msg.q)
    raise MocapError(f"{kind} is not a pose message")
