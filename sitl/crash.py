"""Crash detection: what ends a simulated helicopter's flight.

Pure: a `CrashDetector` is fed each vehicle's truth every frame and returns the crashes it sees.
The world stops a crashed vehicle (motors off for the rest of the run) and logs the event.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sitl.airframe import (
    TRUTH_ROW_ON_GROUND,
    TRUTH_ROW_POS,
    TRUTH_ROW_Q,
    TRUTH_ROW_VEL,
    truth_from_row,
)
from sitl.scenario import ARENA_HEIGHT_M, ARENA_RADIUS_M
from sitl.truth import TruthState

# Limits; numbers are for the CoaX class (rotor diameter 0.342 m).
GROUND_IMPACT_MPS = 1.5  # a toy helicopter's skids take a firm landing, not a fall
MAX_TILT_RAD = math.radians(80.0)  # beyond this the rotors hit the floor or the flight is lost
ROTOR_RADIUS_M = 0.171


@dataclass(frozen=True, slots=True)
class CrashEvent:
    t_us: int
    sysid: int
    kind: str  # "ground-impact", "tilt", "left-arena", "collision"
    detail: str
    other_sysid: int = 0

    def as_dict(self) -> dict[str, object]:
        return {
            "t_us": self.t_us,
            "sysid": self.sysid,
            "event": "crash",
            "kind": self.kind,
            "detail": self.detail,
            "other_sysid": self.other_sysid,
        }


def tilt_rad(q_ned_frd: np.ndarray) -> float:
    """Angle between the body's down axis and NED down."""
    _w, x, y, _z = q_ned_frd
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # R[2, 2]
    return math.acos(max(-1.0, min(1.0, cos_tilt)))


class CrashDetector:
    def __init__(
        self,
        rotor_radius_m: float = ROTOR_RADIUS_M,
        arena_radius_m: float = ARENA_RADIUS_M,
        arena_height_m: float = ARENA_HEIGHT_M,
    ) -> None:
        self.rotor_radius_m = rotor_radius_m
        self.arena_radius_m, self.arena_height_m = arena_radius_m, arena_height_m
        self.crashed: set[int] = set()
        # check_rows' screens, each a little wider than the exact test it leads to.
        self._tilt_screen = 0.5 * (1.0 - math.cos(MAX_TILT_RAD)) - 1e-9  # qx^2 + qy^2
        self._radius_screen_m2 = (arena_radius_m - 1e-6) ** 2
        self._collision_screen_m2 = (2.0 * rotor_radius_m) ** 2 * (1.0 + 1e-9)

    def check(self, truths: Mapping[int, TruthState]) -> list[CrashEvent]:
        """The new crashes among these vehicles (each vehicle crashes once)."""
        events: list[CrashEvent] = []
        for sysid, s in truths.items():
            if sysid in self.crashed:
                continue
            event = self._single(sysid, s)
            if event:
                events.append(event)
        ids = [i for i in truths if i not in self.crashed]
        if len(ids) > 1:
            pos = np.array([truths[i].pos_ned_m for i in ids])
            events += self._collisions(truths[ids[0]].t_us, ids, pos)
        self.crashed.update(e.sysid for e in events)
        return events

    def check_rows(self, t_us: int, sysids: Sequence[int], rows: np.ndarray) -> list[CrashEvent]:
        """check() for truths as sitl.airframe truth rows, shape (N, TRUTH_ROW_LEN), one per
        sysid, all at t_us: the same events in the same order, a few numpy calls for a flock
        in which nobody crashes (a vehicle near a limit gets check()'s own scalar test)."""
        pos = rows[:, TRUTH_ROW_POS : TRUTH_ROW_POS + 3]
        q = rows[:, TRUTH_ROW_Q : TRUTH_ROW_Q + 4]
        if self.crashed:
            keep = [k for k, i in enumerate(sysids) if i not in self.crashed]
            ids = [sysids[k] for k in keep]
            rows, pos, q = rows[keep], pos[keep], q[keep]
        else:
            ids = list(sysids)
        # Screens with a margin, so that rounding never hides a crash from the exact tests:
        # ground impact, tilt (R[2, 2] = cos tilt), leaving the arena's cylinder.
        xy = pos[:, :2]
        near = (
            (rows[:, TRUTH_ROW_ON_GROUND] * rows[:, TRUTH_ROW_VEL + 2] > GROUND_IMPACT_MPS)
            | (np.einsum("ij,ij->i", q[:, 1:3], q[:, 1:3]) > self._tilt_screen)
            | (np.einsum("ij,ij->i", xy, xy) > self._radius_screen_m2)
            | (pos[:, 2] < -self.arena_height_m + 1e-9)
        )
        events: list[CrashEvent] = []
        if near.any():
            for k in np.flatnonzero(near).tolist():
                event = self._single(ids[k], truth_from_row(t_us, rows[k]))
                if event:
                    events.append(event)
        if len(ids) > 1:
            diff = pos[:, None, :] - pos[None, :, :]
            d2 = np.einsum("ijk,ijk->ij", diff, diff)
            np.fill_diagonal(d2, np.inf)
            if d2.min() < self._collision_screen_m2:
                events += self._collisions(t_us, ids, pos)
        self.crashed.update(e.sysid for e in events)
        return events

    def _collisions(self, t_us: int, ids: list[int], pos: np.ndarray) -> list[CrashEvent]:
        """Pairs of these vehicles closer than two rotor radii; pos shape (len(ids), 3)."""
        events = []
        diff = pos[:, None, :] - pos[None, :, :]
        dist = np.sqrt((diff**2).sum(axis=2))
        for a, b in zip(*np.nonzero(np.triu(dist < 2 * self.rotor_radius_m, 1)), strict=True):
            ia, ib = ids[a], ids[b]
            detail = f"{dist[a, b]:.3f} m apart"
            events.append(CrashEvent(t_us, ia, "collision", detail, ib))
            events.append(CrashEvent(t_us, ib, "collision", detail, ia))
        return events

    def _single(self, sysid: int, s: TruthState) -> CrashEvent | None:
        n, e, d = s.pos_ned_m
        if s.on_ground and s.vel_ned_mps[2] > GROUND_IMPACT_MPS:
            return CrashEvent(s.t_us, sysid, "ground-impact", f"{s.vel_ned_mps[2]:.2f} m/s down")
        tilt = tilt_rad(s.q_ned_frd)
        if tilt > MAX_TILT_RAD:
            return CrashEvent(s.t_us, sysid, "tilt", f"{math.degrees(tilt):.0f} deg")
        r = math.hypot(n, e)
        if r > self.arena_radius_m or -d > self.arena_height_m:
            return CrashEvent(s.t_us, sysid, "left-arena", f"r {r:.2f} m, alt {-d:.2f} m")
        return None
