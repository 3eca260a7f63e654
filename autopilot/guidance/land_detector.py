"""Land detection from the navigation estimate: airborne above a small height over home, landed
after a spell low and still. Pure; time enters as dt_s."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from autopilot.guidance.maneuvers import alt_above_home_m
from autopilot.nav_state import NavState
from autopilot.params import ParamGroup, ParamSpec

LAND_DETECTOR_PARAMS = ParamGroup(
    ParamSpec("LNDMC_Z_VEL_MAX", 0.15, 0.02, 1.0, "m/s", "Landed: vertical speed below this"),
    ParamSpec("LNDMC_ALT_GND", 0.15, 0.02, 1.0, "m", "Landed below / airborne above this height"),
    ParamSpec("LNDMC_TRIG_TIME", 1.0, 0.1, 10.0, "s", "Landed: low and still for this long"),
)


class LandDetector:
    """landed starts True (a vehicle is armed on the ground). Heights above home, NED."""

    def __init__(self) -> None:
        self.landed = True
        self.ever_airborne = False
        self._still_s = 0.0

    def reset(self) -> None:
        self.landed = True
        self.ever_airborne = False
        self._still_s = 0.0

    def update(
        self, dt_s: float, nav: NavState, home_ned_m: np.ndarray, p: Mapping[str, float]
    ) -> bool:
        """Advance by dt_s; returns True on the step touchdown is confirmed."""
        alt = alt_above_home_m(np.asarray(nav.pos_ned_m), home_ned_m)
        vz = float(nav.vel_ned_mps[2])
        if not (math.isfinite(alt) and math.isfinite(vz)):
            # No estimate, no decision: a NaN height must never read as "on the floor" (that
            # would idle the motors in the air).
            self._still_s = 0.0
            return False
        if alt > p["LNDMC_ALT_GND"]:
            self.landed = False
            self.ever_airborne = True
            self._still_s = 0.0
            return False
        if self.landed:
            return False
        if abs(vz) < p["LNDMC_Z_VEL_MAX"]:
            self._still_s += dt_s
        else:
            self._still_s = 0.0
        if self._still_s >= p["LNDMC_TRIG_TIME"]:
            self.landed = True
            return True
        return False
