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
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol, overload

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
    return float(_uncertainty(np.maximum(age_s, 0.0), cfg))


def _uncertainty(age_s: np.ndarray, cfg: BeliefConfig) -> np.ndarray:
    """uncertainty_m for ages >= 0, elementwise."""
    return np.minimum(0.5 * cfg.accel_bound_mps2 * age_s * age_s, cfg.uncertainty_max_m)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)  # shared by every belief read from it: nobody may change it
    return a


@dataclass(frozen=True, slots=True)
class StackedFixes:
    """Fixes stacked by sysid, one row each: what the beliefs of a frame are computed from,
    built once when the fixes change (a relay frame arrives), not per neighbour per frame.
    sysid, measured_us: (n,) int64; pos_ned_m, vel_ned_mps: (n, 3) (vel NaN where unknown)."""

    sysid: np.ndarray
    measured_us: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray

    @classmethod
    def of(cls, fixes: Iterable[NeighborFix]) -> StackedFixes:
        rows = sorted(fixes, key=lambda f: int(f.sysid))
        return cls(
            _frozen(np.array([int(f.sysid) for f in rows], dtype=np.int64)),
            _frozen(np.array([int(f.measured_us) for f in rows], dtype=np.int64)),
            _frozen(np.array([f.pos_ned_m for f in rows], dtype=float).reshape(len(rows), 3)),
            _frozen(np.array([f.vel_ned_mps for f in rows], dtype=float).reshape(len(rows), 3)),
        )

    def __len__(self) -> int:
        return len(self.sysid)

    def age_s(self, t_us: int) -> np.ndarray:
        """Seconds since each fix was measured (negative for a fix ahead of t_us)."""
        return (int(t_us) - self.measured_us) * 1e-6

    def where(self, keep: np.ndarray) -> StackedFixes:
        """The rows where keep (a boolean (n,) mask) holds."""
        return StackedFixes(
            _frozen(self.sysid[keep]),
            _frozen(self.measured_us[keep]),
            _frozen(self.pos_ned_m[keep]),
            _frozen(self.vel_ned_mps[keep]),
        )


class NeighborBeliefs(Sequence[NeighborBelief]):
    """The beliefs of one instant, by sysid: a sequence of NeighborBelief whose fields are also
    at hand as arrays, one row per neighbour (sysid, pos_ned_m, vel_ned_mps, age_s,
    uncertainty_m, stale, velocity_known), for the whole-flock arithmetic of separation. The
    NeighborBelief items are made when first read."""

    __slots__ = (
        "_items",
        "age_s",
        "pos_ned_m",
        "stale",
        "sysid",
        "uncertainty_m",
        "vel_ned_mps",
        "velocity_known",
    )

    def __init__(
        self,
        sysid: np.ndarray,
        pos_ned_m: np.ndarray,
        vel_ned_mps: np.ndarray,
        age_s: np.ndarray,
        uncertainty_m: np.ndarray,
        stale: np.ndarray,
        velocity_known: np.ndarray,
    ) -> None:
        self.sysid = _frozen(sysid)
        self.pos_ned_m = _frozen(pos_ned_m)
        self.vel_ned_mps = _frozen(vel_ned_mps)
        self.age_s = _frozen(age_s)
        self.uncertainty_m = _frozen(uncertainty_m)
        self.stale = _frozen(stale)
        self.velocity_known = _frozen(velocity_known)
        self._items: list[NeighborBelief] | None = None

    @classmethod
    def of(cls, beliefs: Sequence[NeighborBelief]) -> NeighborBeliefs:
        """Beliefs as NeighborBeliefs (themselves when they already are), in their order."""
        if isinstance(beliefs, NeighborBeliefs):
            return beliefs
        n = len(beliefs)
        return cls(
            np.array([b.sysid for b in beliefs], dtype=np.int64),
            np.array([b.pos_ned_m for b in beliefs], dtype=float).reshape(n, 3),
            np.array([b.vel_ned_mps for b in beliefs], dtype=float).reshape(n, 3),
            np.array([b.age_s for b in beliefs], dtype=float),
            np.array([b.uncertainty_m for b in beliefs], dtype=float),
            np.array([b.stale for b in beliefs], dtype=bool),
            np.array([b.velocity_known for b in beliefs], dtype=bool),
        )

    def _all(self) -> list[NeighborBelief]:
        if self._items is None:
            self._items = [
                NeighborBelief(s, p, v, a, u, st, kn)
                for s, p, v, a, u, st, kn in zip(
                    self.sysid.tolist(),
                    self.pos_ned_m,
                    self.vel_ned_mps,
                    self.age_s.tolist(),
                    self.uncertainty_m.tolist(),
                    self.stale.tolist(),
                    self.velocity_known.tolist(),
                    strict=True,
                )
            ]
        return self._items

    def __len__(self) -> int:
        return len(self.sysid)

    @overload
    def __getitem__(self, k: int) -> NeighborBelief: ...
    @overload
    def __getitem__(self, k: slice) -> list[NeighborBelief]: ...
    def __getitem__(self, k: int | slice) -> NeighborBelief | list[NeighborBelief]:
        return self._all()[k]

    def __iter__(self) -> Iterator[NeighborBelief]:
        return iter(self._all())


NO_BELIEFS = NeighborBeliefs(
    np.zeros(0, dtype=np.int64),
    np.zeros((0, 3)),
    np.zeros((0, 3)),
    np.zeros(0),
    np.zeros(0),
    np.zeros(0, dtype=bool),
    np.zeros(0, dtype=bool),
)


def predict(fixes: StackedFixes, t_us: int, cfg: BeliefConfig) -> NeighborBeliefs:
    """The beliefs about stacked fixes at t_us (module doc), all rows at once. A fix slightly in
    the future (clock offsets of a frame) counts as age 0."""
    if not len(fixes):
        return NO_BELIEFS  # alone in the arena: no array work every frame
    age = np.maximum(fixes.age_s(t_us), 0.0)
    vel = fixes.vel_ned_mps
    known = np.isfinite(vel).all(axis=1)
    vel = np.where(known[:, None], vel, 0.0)
    stale = age > cfg.stale_s
    return NeighborBeliefs(
        sysid=fixes.sysid,
        pos_ned_m=fixes.pos_ned_m + vel * np.minimum(age, cfg.stale_s)[:, None],
        vel_ned_mps=np.where(stale[:, None], 0.0, vel),
        age_s=age,
        uncertainty_m=_uncertainty(age, cfg),
        stale=stale,
        velocity_known=known,
    )


def belief(fix: NeighborFix, t_us: int, cfg: BeliefConfig) -> NeighborBelief:
    """The belief about one neighbour at t_us."""
    return predict(StackedFixes.of([fix]), t_us, cfg)[0]


def beliefs(fixes: Iterable[NeighborFix], t_us: int, cfg: BeliefConfig) -> NeighborBeliefs:
    """Beliefs about every neighbour whose fix has a finite position, by sysid."""
    stacked = StackedFixes.of(fixes)
    return predict(stacked.where(np.isfinite(stacked.pos_ned_m).all(axis=1)), t_us, cfg)
