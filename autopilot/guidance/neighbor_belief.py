"""What a vehicle believes about each neighbour now, from the last fix the tracking relay sent.

A fix is a mocap measurement of a neighbour taken at `measured_us` (vehicle clock). Its belief at a
later t_us is where it is predicted to be and how far from that it may be:

- prediction: the fix moved on its measured velocity for the fix's age (the relay's latency and
  the radio's delay are thus compensated), but never for longer than `stale_s`: a neighbour we
  have not heard from for longer is an obstacle at its last predicted place, not a vehicle
  flying on forever;
- uncertainty: the radius of the set it can have reached off that prediction with accelerations
  up to `accel_bound_mps2`, 0.5 a t^2, capped at `uncertainty_max_m` (a vehicle that lost its
  mocap holds by failsafe, so it stays near its last fix; without the cap a lost neighbour
  would fill the arena).

A fix older than `stale_s` is stale: FLOCK stops treating it as a flock member, separation takes
full responsibility for keeping clear of it and refuses to start a move towards it.

Pure: arena NED, SI units, time as t_us.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class NeighborFix(Protocol):
    """One mocap fix of another vehicle (autopilot.mavlink.neighbors.Neighbor is one)."""

    @property
    def sysid(self) -> int: ...
    @property
    def measured_us(self) -> int: ...
    @property
    def pos_ned_m(self) -> np.ndarray: ...
    @property
    def vel_ned_mps(self) -> np.ndarray: ...  # NaN when the relay had no velocity


@dataclass(frozen=True, slots=True)
class BeliefConfig:
    """stale_s: a fix older than this is stale (and no longer carried on its velocity).
    accel_bound_mps2, uncertainty_max_m: the uncertainty growth (module doc)."""

    stale_s: float
    accel_bound_mps2: float
    uncertainty_max_m: float

    def __post_init__(self) -> None:
        for name in ("stale_s", "accel_bound_mps2", "uncertainty_max_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"BeliefConfig.{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True, slots=True)
class NeighborBelief:
    """A neighbour at one instant. pos_ned_m, vel_ned_mps: shape (3,), the prediction (velocity
    zero where the fix had none); age_s: since the fix was measured; uncertainty_m: radius about
    the prediction; velocity_known: the fix carried a velocity."""

    sysid: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    age_s: float
    uncertainty_m: float
    stale: bool
    velocity_known: bool


def uncertainty_m(age_s: float, cfg: BeliefConfig) -> float:
    """Radius about the prediction a neighbour may be in, age_s after its fix."""
    age = max(age_s, 0.0)
    return min(0.5 * cfg.accel_bound_mps2 * age * age, cfg.uncertainty_max_m)


def belief(fix: NeighborFix, t_us: int, cfg: BeliefConfig) -> NeighborBelief:
    """The belief about one neighbour at t_us. A fix slightly in the future (clock offsets of a
    frame) counts as age 0."""
    age = max((int(t_us) - int(fix.measured_us)) * 1e-6, 0.0)
    pos = np.asarray(fix.pos_ned_m, dtype=float)
    vel = np.asarray(fix.vel_ned_mps, dtype=float)
    # ndarray methods, not np.all(...): the same test without numpy's dispatch layers (this runs
    # for every neighbour every frame)
    known = bool(np.isfinite(vel).all())
    vel = vel if known else np.zeros(3)
    return NeighborBelief(
        sysid=int(fix.sysid),
        pos_ned_m=pos + vel * min(age, cfg.stale_s),
        vel_ned_mps=vel if age <= cfg.stale_s else np.zeros(3),
        age_s=age,
        uncertainty_m=uncertainty_m(age, cfg),
        stale=age > cfg.stale_s,
        velocity_known=known,
    )


def beliefs(fixes: Iterable[NeighborFix], t_us: int, cfg: BeliefConfig) -> list[NeighborBelief]:
    """Beliefs about every neighbour whose fix has a finite position, by sysid."""
    out = [belief(f, t_us, cfg) for f in fixes if np.isfinite(np.asarray(f.pos_ned_m, float)).all()]
    return sorted(out, key=lambda b: b.sysid)
