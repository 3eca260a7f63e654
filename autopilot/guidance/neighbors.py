"""The other vehicles as mocap last saw them: the table the flock mode and separation will read.

The tracking relay sends one frame per mocap capture, split into messages of up to 8 entries
(US_NEIGHBOR_LIST). The MAVLink endpoint decodes each message into a NeighborFrame of typed
reports (arena NED, SI units, measurement time on the vehicle clock) and hands it to the
commander, which keeps this table: the latest valid report per neighbour, "who is fresh at
t_us", and the relay frames lost (gaps in seq) and reports refused, for US_FLOCK_STATUS. Pure and
cheap: a dict update per report, no clock of its own; the entries stacked as arrays
(StackedFixes) once per change, for the beliefs every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.guidance.neighbor_belief import StackedFixes
from flightcore.finite import all_finite

MAX_POSITION_M = 1000.0
# In SITL the relay stamps a frame with the time of the HAL frame that follows it, so an entry can
# be up to one HAL period "ahead" of the vehicle clock when read; more than this is a wrong clock.
MAX_LEAD_S = 0.05
_SEQ_MASK = 0xFFFF  # the relay's frame seq is a uint16 that wraps


@dataclass(frozen=True, slots=True)
class Neighbor:
    """One other vehicle as mocap saw it. measured_us: vehicle time of the measurement.
    pos_ned_m, vel_ned_mps shape (3,) (pos NaN when not valid, vel NaN when not valid); yaw_rad
    NaN when not valid; coasting: the relay extrapolated this track (markers lost)."""

    sysid: int
    measured_us: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    yaw_rad: float
    coasting: bool = False

    def age_s(self, t_us: int) -> float:
        return (t_us - self.measured_us) * 1e-6


@dataclass(frozen=True, slots=True)
class NeighborFrame:
    """One part of one relay frame, for the vehicle for_sysid: part part_index of frame seq."""

    for_sysid: int
    seq: int
    part_index: int
    reports: tuple[Neighbor, ...]


class NeighborTable:
    """The latest valid report per neighbour sysid."""

    def __init__(self) -> None:
        self._entries: dict[int, Neighbor] = {}
        self._stacked: StackedFixes | None = None  # the entries, by sysid; None: to be made
        self._last_seq: int | None = None
        self.lost_frames = 0
        self.rejected_entries = 0

    def __len__(self) -> int:
        return len(self._entries)

    def add(self, frame: NeighborFrame) -> int:
        """Take one frame part; returns how many neighbours it updated. Reports that are no
        neighbour (system id 0 or the receiver's own) or have no usable position (not valid,
        non-finite, absurdly far) are counted and skipped."""
        if frame.part_index == 0:
            if self._last_seq is not None:
                gap = (frame.seq - self._last_seq) & _SEQ_MASK
                if 1 < gap < (_SEQ_MASK + 1) // 2:
                    self.lost_frames += gap - 1
            self._last_seq = frame.seq
        updated = 0
        for report in frame.reports:
            pos = np.asarray(report.pos_ned_m, dtype=float)
            # Scalar tests of the components (NaN is never within the bound): numpy's
            # reductions cost more than the three comparisons, for every report of every frame.
            if (
                report.sysid in (0, frame.for_sysid)
                or pos.shape != (3,)
                or not all(abs(c) <= MAX_POSITION_M for c in pos.tolist())
            ):
                self.rejected_entries += 1
                continue
            old = self._entries.get(report.sysid)
            if old is not None and old.measured_us > report.measured_us:
                continue  # a late, older datagram must not overwrite a newer fix
            vel = np.asarray(report.vel_ned_mps, dtype=float)
            if vel.shape != (3,) or not all_finite(vel):
                report = Neighbor(
                    report.sysid,
                    report.measured_us,
                    pos,
                    np.full(3, np.nan),
                    report.yaw_rad,
                    report.coasting,
                )
            self._entries[report.sysid] = report
            updated += 1
        if updated:
            self._stacked = None
        return updated

    def stacked(self) -> StackedFixes:
        """Every entry, by sysid, as arrays (made again only after the table changed)."""
        if self._stacked is None:
            self._stacked = StackedFixes.of(self._entries.values())
        return self._stacked

    def fresh_stacked(self, t_us: int, max_age_s: float) -> StackedFixes:
        """fresh() as arrays."""
        stacked = self.stacked()
        if not len(stacked):
            return stacked
        age = stacked.age_s(t_us)
        keep = (age >= -MAX_LEAD_S) & (age <= max_age_s)
        return stacked if keep.all() else stacked.where(keep)

    def fresh(self, t_us: int, max_age_s: float) -> list[Neighbor]:
        """Neighbours measured within max_age_s before t_us, by sysid."""
        return [
            n for _, n in sorted(self._entries.items()) if -MAX_LEAD_S <= n.age_s(t_us) <= max_age_s
        ]

    def stale_count(self, t_us: int, max_age_s: float) -> int:
        return len(self._entries) - len(self.fresh(t_us, max_age_s))

    def prune(self, t_us: int, forget_after_s: float) -> None:
        """Forget neighbours not seen for forget_after_s (vehicles that left the flock)."""
        if not self._entries or (self.stacked().age_s(t_us) <= forget_after_s).all():
            return  # the usual case, every frame: nobody to forget
        self._entries = {k: n for k, n in self._entries.items() if n.age_s(t_us) <= forget_after_s}
        self._stacked = None
