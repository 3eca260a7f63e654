"""What a motion-capture system delivers, and the interface every mocap feed offers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sitl.sensors import validate

MAX_VEHICLE_SYSID = 250


@dataclass(frozen=True, slots=True)
class MocapSample:
    """One rigid body's pose in one mocap frame.

    sysid: the MAVLink system id of the vehicle the rigid body belongs to (1..250).
    capture_t_us: when the cameras captured it (sim time in SITL), not when it arrived.
    pos_ned_m: arena NED, shape (3,), read-only.
    q_ned_frd: attitude [w, x, y, z] mapping FRD into NED, unit norm, shape (4,), read-only.
    """

    sysid: int
    capture_t_us: int
    pos_ned_m: np.ndarray
    q_ned_frd: np.ndarray

    def __post_init__(self) -> None:
        sysid = validate.integer("MocapSample.sysid", self.sysid, minimum=1)
        if sysid > MAX_VEHICLE_SYSID:
            raise ValueError(f"MocapSample.sysid must be in 1..250, got {sysid}")
        t_us = validate.integer("MocapSample.capture_t_us", self.capture_t_us)
        object.__setattr__(self, "sysid", sysid)
        object.__setattr__(self, "capture_t_us", t_us)
        pos = np.array(self.pos_ned_m, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(
                f"MocapSample.pos_ned_m must be 3 finite numbers, got {self.pos_ned_m!r}"
            )
        q = np.array(self.q_ned_frd, dtype=float)
        norm = float(np.linalg.norm(q)) if q.shape == (4,) else float("nan")
        if not np.isfinite(norm) or abs(norm - 1.0) > 1e-3:
            raise ValueError(
                f"MocapSample.q_ned_frd must be a unit quaternion, got {self.q_ned_frd!r}"
            )
        q = q / norm
        pos.setflags(write=False)
        q.setflags(write=False)
        object.__setattr__(self, "pos_ned_m", pos)
        object.__setattr__(self, "q_ned_frd", q)

    @classmethod
    def trusted(
        cls, sysid: int, capture_t_us: int, pos_ned_m: np.ndarray, q_ned_frd: np.ndarray
    ) -> MocapSample:
        """A sample made by our own simulation, without the checks: a plain int sysid in
        1..250 and time, read-only float arrays pos_ned_m (3,) and a unit q_ned_frd (4,). The
        simulated mocap makes thousands a second; feeds from outside use the constructor."""
        sample = object.__new__(cls)
        object.__setattr__(sample, "sysid", sysid)
        object.__setattr__(sample, "capture_t_us", capture_t_us)
        object.__setattr__(sample, "pos_ned_m", pos_ned_m)
        object.__setattr__(sample, "q_ned_frd", q_ned_frd)
        return sample


class MocapSource(Protocol):
    """A feed of mocap samples: simulated, replayed from a file, or a real system's client."""

    def poll(self, t_us: int) -> list[MocapSample]:
        """Samples that have arrived by t_us and were not returned before, oldest capture first."""
        ...
