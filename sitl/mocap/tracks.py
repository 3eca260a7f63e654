"""Per-vehicle tracks of the tracking relay: last pose, velocity by filtered finite differences,
freshness and coasting. Pure: time comes with every call."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.mocap.sample import MocapSample


@dataclass(frozen=True, slots=True)
class TrackView:
    """A track as seen at one relay instant.

    pos_ned_m: the last measurement while fresh; extrapolated on the velocity while coasting.
    age_s: time since the last measurement's capture.
    """

    sysid: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    yaw_rad: float
    age_s: float
    fresh: bool
    velocity_valid: bool
    last: MocapSample


class Track:
    """One vehicle as the mocap feed sees it.

    velocity_tau_s: time constant of the first-order filter on finite-difference velocities (mm
        noise differenced at 120 Hz is about 0.2 m/s raw; 50 ms brings it to a few cm/s).
    velocity_reset_s: a gap longer than this between two captures restarts the velocity.
    """

    def __init__(self, first: MocapSample, velocity_tau_s: float, velocity_reset_s: float):
        self.sysid = first.sysid
        self.last = first
        self.vel_ned_mps = np.zeros(3)
        self.velocity_valid = False
        self.samples = 1
        self._tau_s = velocity_tau_s
        self._reset_s = velocity_reset_s

    def update(self, sample: MocapSample) -> bool:
        """Take a newer sample of this vehicle; older or duplicate captures are ignored (False)."""
        if sample.sysid != self.sysid:
            raise ValueError(f"sample of vehicle {sample.sysid} given to track {self.sysid}")
        dt_s = (sample.capture_t_us - self.last.capture_t_us) * 1e-6
        if dt_s <= 0.0:
            return False
        # Plain floats on 3-vectors (the same IEEE arithmetic as numpy's, at a fraction of
        # the call cost: the relay updates every track at the capture rate).
        x1, y1, z1 = sample.pos_ned_m.tolist()
        x0, y0, z0 = self.last.pos_ned_m.tolist()
        raw = ((x1 - x0) / dt_s, (y1 - y0) / dt_s, (z1 - z0) / dt_s)
        if dt_s > self._reset_s:
            self.vel_ned_mps = np.zeros(3)
            self.velocity_valid = False
        elif not self.velocity_valid:
            self.vel_ned_mps = np.array(raw)
            self.velocity_valid = True
        else:
            # Exact discretisation of a first-order lag for an uneven sample interval.
            alpha = 1.0 - math.exp(-dt_s / self._tau_s) if self._tau_s > 0.0 else 1.0
            vx, vy, vz = self.vel_ned_mps.tolist()
            self.vel_ned_mps = np.array(
                (vx + alpha * (raw[0] - vx), vy + alpha * (raw[1] - vy), vz + alpha * (raw[2] - vz))
            )
        self.last = sample
        self.samples += 1
        return True

    def view(self, t_us: int, fresh_age_s: float) -> TrackView:
        """The track at relay time t_us: fresh if the last capture is at most fresh_age_s old,
        otherwise coasting (extrapolated on the velocity when it is valid)."""
        age_s = max((t_us - self.last.capture_t_us) * 1e-6, 0.0)
        fresh = age_s <= fresh_age_s
        pos = self.last.pos_ned_m
        if not fresh and self.velocity_valid:
            pos = pos + self.vel_ned_mps * age_s
        w, x, y, z = self.last.q_ned_frd
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return TrackView(
            self.sysid,
            pos,
            self.vel_ned_mps.copy(),
            yaw,
            age_s,
            fresh,
            self.velocity_valid,
            self.last,
        )
