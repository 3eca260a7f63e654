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


def neighbor_frame(msg: mavlink.MAVLink_us_neighbor_list_message, own_sysid: int) -> NeighborFrame:
    """One message for the vehicle own_sysid as a NeighborFrame of its first `count` entries."""
    n = min(int(msg.count), ENTRIES_PER_MESSAGE)
    flags = [int(f) for f in msg.flags[:n]]
    # The entries' vectors made as two arrays for the whole message (each report holds a row):
    # one small array per vector per entry cost more than the rest of the decoding.
    pos = np.column_stack((msg.x[:n], msg.y[:n], msg.z[:n])).astype(float)
    vel = np.column_stack((msg.vx[:n], msg.vy[:n], msg.vz[:n])).astype(float)
    pos[[not f & mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID for f in flags]] = math.nan
    vel[[not f & mavlink.US_NEIGHBOR_FLAGS_VELOCITY_VALID for f in flags]] = math.nan
    time_usec = int(msg.time_usec)
    reports = tuple(
        Neighbor(
            sysid=int(msg.sysid[i]),
            measured_us=time_usec - int(msg.age[i]) * 1000,
            pos_ned_m=pos[i],
            vel_ned_mps=vel[i],
            yaw_rad=(
                units.rad_from_cdeg(msg.yaw[i])
                if flags[i] & mavlink.US_NEIGHBOR_FLAGS_YAW_VALID
                else math.nan
            ),
            coasting=bool(flags[i] & mavlink.US_NEIGHBOR_FLAGS_COASTING),
        )
        for i in range(n)
    )
    return NeighborFrame(own_sysid, int(msg.seq), int(msg.part_index), reports)
