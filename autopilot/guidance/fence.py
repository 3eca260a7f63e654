"""The arena fence: one cylinder every position input, every velocity setpoint and the geofence
failsafe are judged against (docs/failsafes.md, "Geofence").

The arena is a cylinder of radius GF_RADIUS about the arena origin and GF_MAX_ALT above the floor
(z = 0, NED: up is negative z). Three nested surfaces:

- the breach line, GF_MARGIN inside the wall: an estimate beyond it is a breach (the failsafe);
- the target boundary, one more margin inside: where a breach recovery stops, and where targets
  that must not be refused (an OFFBOARD position stream) are clamped to;
- targets beyond the breach line are refused with a reason (missions, goto, takeoff, return).

Velocity setpoints toward the wall are limited near it so the vehicle stops at the target
boundary, a margin short of the breach line (the margin absorbs the velocity loop's lag): the
outward speed is at most sqrt(2 a d) for the distance d left and the braking deceleration a.
Pure functions; positions arena NED metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightcore.finite import all_finite


@dataclass(frozen=True, slots=True)
class ArenaFence:
    radius_m: float = 6.0
    alt_m: float = 6.0
    margin_m: float = 0.5

    @property
    def breach_radius_m(self) -> float:
        return self.radius_m - self.margin_m

    @property
    def breach_alt_m(self) -> float:
        return self.alt_m - self.margin_m

    @property
    def target_radius_m(self) -> float:
        return max(self.breach_radius_m - self.margin_m, 0.0)

    @property
    def target_alt_m(self) -> float:
        return max(self.breach_alt_m - self.margin_m, 0.0)

    def breached(self, pos_ned_m: np.ndarray) -> bool:
        """Beyond the breach line. A non-finite position counts: we cannot know we are inside."""
        pos = np.asarray(pos_ned_m, dtype=float)
        if not all_finite(pos):
            return True
        return math.hypot(pos[0], pos[1]) > self.breach_radius_m or -pos[2] > self.breach_alt_m

    def refusal(self, pos_ned_m: np.ndarray, what: str = "target") -> str:
        """Why a target position is refused ("" when it is inside the breach line)."""
        pos = np.asarray(pos_ned_m, dtype=float)
        if not np.all(np.isfinite(pos)):
            return f"{what} not finite"
        r = math.hypot(pos[0], pos[1])
        if r > self.breach_radius_m:
            return f"{what} outside arena (r {r:.1f} m > {self.breach_radius_m:.1f} m)"
        if -pos[2] > self.breach_alt_m:
            return f"{what} above arena ({-pos[2]:.1f} m > {self.breach_alt_m:.1f} m)"
        return ""

    def clamped(self, pos_ned_m: np.ndarray) -> np.ndarray:
        """The nearest point inside the target boundary (one margin inside the breach line)."""
        pos = np.array(pos_ned_m, dtype=float)
        r = math.hypot(pos[0], pos[1])
        if r > self.target_radius_m and r > 0.0:
            pos[:2] *= self.target_radius_m / r
        pos[2] = max(pos[2], -self.target_alt_m)
        return pos

    def limit_velocity(
        self,
        pos_ned_m: np.ndarray,
        vel_ned_mps: np.ndarray,
        brake_xy_mps2: float,
        brake_z_mps2: float,
    ) -> np.ndarray:
        """vel with its outward and upward parts cut so the vehicle at pos can stop, braking at
        brake_xy_mps2 / brake_z_mps2, at the target boundary (zero at and beyond it). Other
        parts are kept; NaN (axis not controlled) stays NaN."""
        pos = np.asarray(pos_ned_m, dtype=float)
        vel = np.array(vel_ned_mps, dtype=float)
        if not np.all(np.isfinite(pos)):
            return vel
        r = math.hypot(pos[0], pos[1])
        if r > 1e-6 and np.all(np.isfinite(vel[:2])) and brake_xy_mps2 > 0.0:
            out_dir = pos[:2] / r
            v_out = float(vel[:2] @ out_dir)
            v_max = math.sqrt(2.0 * brake_xy_mps2 * max(self.target_radius_m - r, 0.0))
            if v_out > v_max:
                vel[:2] -= (v_out - v_max) * out_dir
        if math.isfinite(vel[2]) and brake_z_mps2 > 0.0:
            up_max = math.sqrt(2.0 * brake_z_mps2 * max(self.target_alt_m + pos[2], 0.0))
            if -vel[2] > up_max:
                vel[2] = -up_max
        return vel
