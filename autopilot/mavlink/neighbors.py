"""US_NEIGHBOR_LIST -> the typed NeighborFrame the commander keeps in its neighbour table.

Each entry is stamped: measured at time_usec - age. The validity flags become values (NaN where
not valid); which reports are usable is the table's to say (autopilot/guidance/neighbors.py).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.guidance.neighbors import Neighbor, NeighborFrame
from autopilot.mavlink import units
from dialect import mavlink

ENTRIES_PER_MESSAGE = 8
_NAN3 = (math.nan, math.nan, math.nan)


def neighbor_frame(msg: mavlink.MAVLink_us_neighbor_list_message, own_sysid: int) -> NeighborFrame:
    """One message for the vehicle own_sysid as a NeighborFrame of its first `count` entries."""
    reports = []
    for i in range(min(int(msg.count), ENTRIES_PER_MESSAGE)):
        flags = int(msg.flags[i])
        pos = (msg.x[i], msg.y[i], msg.z[i])
        vel = (msg.vx[i], msg.vy[i], msg.vz[i])
        reports.append(
            Neighbor(
                sysid=int(msg.sysid[i]),
                measured_us=int(msg.time_usec) - int(msg.age[i]) * 1000,
                pos_ned_m=np.array(
                    pos if flags & mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID else _NAN3, dtype=float
                ),
                vel_ned_mps=np.array(
                    vel if flags & mavlink.US_NEIGHBOR_FLAGS_VELOCITY_VALID else _NAN3, dtype=float
                ),
                yaw_rad=(
                    units.rad_from_cdeg(msg.yaw[i])
                    if flags & mavlink.US_NEIGHBOR_FLAGS_YAW_VALID
                    else math.nan
                ),
                coasting=bool(flags & mavlink.US_NEIGHBOR_FLAGS_COASTING),
            )
        )
    return NeighborFrame(own_sysid, int(msg.seq), int(msg.part_index), tuple(reports))
