"""Crash detection: what ends a simulated helicopter's flight.

Pure: a `CrashDetector` is fed each vehicle's truth every frame and returns the crashes it sees.
The world stops a crashed vehicle (motors off for the rest of the run) and logs the event.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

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
    def __init__(self, rotor_radius_m: float = ROTOR_RADIUS_M) -> None:
        self.rotor_radius_m = rotor_radius_m
        self.crashed: set[int] = set()

    def check(self, truths: Mapping[int, TruthState]) -> list[CrashEvent]:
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
            diff = pos[:, None, :] - pos[None, :, :]
            dist = np.sqrt((diff**2).sum(axis=2))
            for a, b in zip(*np.nonzero(np.triu(dist < 2 * self.rotor_radius_m, 1)), strict=True):
                ia, ib = ids[a], ids[b]
                t = truths[ia].t_us
                detail = f"{dist[a, b]:.3f} m apart"
                events.append(CrashEvent(t, ia, "collision", detail, ib))
                events.append(CrashEvent(t, ib, "collision", detail, ia))
        self.crashed.update(e.sysid for e in events)
        return events

    @staticmethod
    def _single(sysid: int, s: TruthState) -> CrashEvent | None:
        n, e, d = s.pos_ned_m
        if s.on_ground and s.vel_ned_mps[2] > GROUND_IMPACT_MPS:
            return CrashEvent(s.t_us, sysid, "ground-impact", f"{s.vel_ned_mps[2]:.2f} m/s down")
        tilt = tilt_rad(s.q_ned_frd)
        if tilt > MAX_TILT_RAD:
            return CrashEvent(s.t_us, sysid, "tilt", f"{math.degrees(tilt):.0f} deg")
        r = math.hypot(n, e)
        if r > ARENA_RADIUS_M or -d > ARENA_HEIGHT_M:
            return CrashEvent(s.t_us, sysid, "left-arena", f"r {r:.2f} m, alt {-d:.2f} m")
        return None
