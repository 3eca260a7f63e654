"""US_NEIGHBOR_LIST -> a table of the other vehicles, with ages, for the flock mode.

The relay sends one frame per mocap capture, split into part_count messages of up to 8 entries.
Each entry is stamped: measured at time_usec - age. The table keeps the latest entry per neighbour
and answers "who is fresh at t_us" on the vehicle clock; it also counts relay frames lost (gaps
in seq) for US_FLOCK_STATUS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.mavlink import units
from dialect import mavlink

ENTRIES_PER_MESSAGE = 8
MAX_POSITION_M = 1000.0
# In SITL the relay stamps a frame with the time of the HAL frame that follows it, so an entry can
# be up to one HAL period "ahead" of the vehicle clock when read; more than this is a wrong clock.
MAX_LEAD_S = 0.05


@dataclass(frozen=True, slots=True)
class Neighbor:
    """One other vehicle as mocap saw it. measured_us: vehicle time of the measurement.
    pos_ned_m, vel_ned_mps shape (3,) (vel NaN when not valid); yaw_rad NaN when not valid."""

    sysid: int
    measured_us: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    yaw_rad: float
    flags: int

    def age_s(self, t_us: int) -> float:
        return (t_us - self.measured_us) * 1e-6

    @property
    def coasting(self) -> bool:
        return bool(self.flags & mavlink.US_NEIGHBOR_FLAGS_COASTING)


class NeighborTable:
    """The latest valid entry per neighbour sysid."""

    def __init__(self, own_sysid: int) -> None:
        self._own = own_sysid
        self._entries: dict[int, Neighbor] = {}
        self._last_seq: int | None = None
        self.lost_frames = 0
        self.rejected_entries = 0

    def __len__(self) -> int:
        return len(self._entries)

    def add(self, msg: mavlink.MAVLink_us_neighbor_list_message) -> int:
        """Parse one US_NEIGHBOR_LIST; returns how many entries it updated. Invalid entries (no
        position flag, non-finite, absurd positions, our own sysid) are counted and skipped."""
        if msg.part_index == 0:
            if self._last_seq is not None:
                gap = (msg.seq - self._last_seq) & 0xFFFF
                if 1 < gap < 0x8000:
                    self.lost_frames += gap - 1
            self._last_seq = msg.seq
        count = min(int(msg.count), ENTRIES_PER_MESSAGE)
        updated = 0
        for i in range(count):
            sysid, flags = int(msg.sysid[i]), int(msg.flags[i])
            pos = np.array([msg.x[i], msg.y[i], msg.z[i]], dtype=float)
            if (
                sysid in (0, self._own)
                or not flags & mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID
                or not np.all(np.isfinite(pos))
                or np.any(np.abs(pos) > MAX_POSITION_M)
            ):
                self.rejected_entries += 1
                continue
            vel = np.array([msg.vx[i], msg.vy[i], msg.vz[i]], dtype=float)
            if not flags & mavlink.US_NEIGHBOR_FLAGS_VELOCITY_VALID or not np.all(np.isfinite(vel)):
                vel = np.full(3, math.nan)
            yaw = (
                units.rad_from_cdeg(msg.yaw[i])
                if flags & mavlink.US_NEIGHBOR_FLAGS_YAW_VALID
                else math.nan
            )
            measured_us = int(msg.time_usec) - int(msg.age[i]) * 1000
            old = self._entries.get(sysid)
            if old is not None and old.measured_us > measured_us:
                continue  # a late, older datagram must not overwrite a newer fix
            self._entries[sysid] = Neighbor(sysid, measured_us, pos, vel, yaw, flags)
            updated += 1
        return updated

    def fresh(self, t_us: int, max_age_s: float) -> list[Neighbor]:
        """Neighbours measured within max_age_s before t_us, by sysid."""
        return [
            n for _, n in sorted(self._entries.items()) if -MAX_LEAD_S <= n.age_s(t_us) <= max_age_s
        ]

    def stale_count(self, t_us: int, max_age_s: float) -> int:
        return len(self._entries) - len(self.fresh(t_us, max_age_s))

    def prune(self, t_us: int, forget_after_s: float) -> None:
        """Forget neighbours not seen for forget_after_s (vehicles that left the flock)."""
        self._entries = {k: n for k, n in self._entries.items() if n.age_s(t_us) <= forget_after_s}
