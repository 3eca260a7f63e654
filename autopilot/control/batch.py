"""The batch observation layout: what a controller reads for N rows at once (N vehicles of a
fleet, or N candidate controllers of a population flying N copies of a task).

Arena NED world frame, FRD body frame, SI units, quaternions scalar-first [w, x, y, z] mapping FRD
into NED (as autopilot.nav_state). Row i of every array belongs to row i of the controller.

`NavBatch` is the estimate (NavState without covariances and health), `SetpointBatch` what
guidance asks (autopilot.setpoint.Setpoint); in a SetpointBatch NaN means "not set", for a
whole field or per component, exactly as None and NaN components do in a Setpoint. `of()` stacks
single objects; `one()` is the cheap N = 1 view the single-vehicle calls use.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint

_NAN3 = np.full((1, 3), math.nan)
_NAN3.flags.writeable = False
_FALSE = np.zeros(1, dtype=bool)
_FALSE.flags.writeable = False
_TRUE = np.ones(1, dtype=bool)
_TRUE.flags.writeable = False


@dataclass(frozen=True, slots=True)
class NavBatch:
    """N estimates.

    t_us (N,) int64: the time of each estimate (the actuator frames the mixer makes carry it).
    pos_ned_m, vel_ned_mps (N, 3); q_ned_frd (N, 4); euler_rad (N, 3) roll, pitch, yaw (ZYX) of
    the same attitude; omega_frd_radps (N, 3) bias-corrected body rates.
    """

    t_us: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_ned_frd: np.ndarray
    euler_rad: np.ndarray
    omega_frd_radps: np.ndarray

    @property
    def n(self) -> int:
        return int(self.t_us.shape[0])

    @classmethod
    def one(cls, nav: NavState) -> NavBatch:
        return cls(
            np.array([nav.t_us], dtype=np.int64),
            np.asarray(nav.pos_ned_m, dtype=float).reshape(1, -1),
            np.asarray(nav.vel_ned_mps, dtype=float).reshape(1, -1),
            np.asarray(nav.q_ned_frd, dtype=float).reshape(1, -1),
            np.asarray(nav.euler_rad, dtype=float).reshape(1, -1),
            np.asarray(nav.omega_frd_radps, dtype=float).reshape(1, -1),
        )

    @classmethod
    def of(cls, navs: Sequence[NavState]) -> NavBatch:
        if len(navs) == 1:
            return cls.one(navs[0])

        def rows(name: str, width: int) -> np.ndarray:
            out = np.array([getattr(n, name) for n in navs], dtype=float)
            if out.shape != (len(navs), width):
                raise ValueError(f"nav.{name} must have shape ({width},) in every row")
            return out

        return cls(
            np.array([n.t_us for n in navs], dtype=np.int64),
            rows("pos_ned_m", 3),
            rows("vel_ned_mps", 3),
            rows("q_ned_frd", 4),
            rows("euler_rad", 3),
            rows("omega_frd_radps", 3),
        )


def _vec_rows(sp: Setpoint, name: str) -> np.ndarray:
    v = getattr(sp, name)
    if v is None:
        return _NAN3
    a = np.asarray(v, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"setpoint.{name} must have shape (3,), got {a.shape}")
    return a.reshape(1, 3)


def _scalar(v: float | None) -> float:
    return math.nan if v is None else float(v)


@dataclass(frozen=True, slots=True)
class SetpointBatch:
    """N setpoints; NaN = not set.

    pos_ned_m, vel_ned_mps (velocity feed-forward when a position is set), accel_ned_mps2
    (feed-forward): (N, 3). yaw_rad, yaw_rate_radps: (N,). roll_rad, pitch_rad, thrust_frac
    (0..1 of the collective range): (N,), stabilised / manual flight. idle (N,) bool: motors
    stopped, the controller's state of that row reset.

    Which loops close follows autopilot.setpoint: per axis, a position closes position and
    velocity; a velocity alone closes velocity; else the horizontal axes take roll/pitch and the
    vertical axis thrust_frac.
    """

    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    accel_ned_mps2: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_radps: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    thrust_frac: np.ndarray
    idle: np.ndarray

    @property
    def n(self) -> int:
        return int(self.idle.shape[0])

    @classmethod
    def one(cls, sp: Setpoint) -> SetpointBatch:
        """ValueError (naming the field) for a vector that is not of shape (3,)."""
        return cls(
            _vec_rows(sp, "pos_ned_m"),
            _vec_rows(sp, "vel_ned_mps"),
            _vec_rows(sp, "accel_ned_mps2"),
            np.array([_scalar(sp.yaw_rad)]),
            np.array([_scalar(sp.yaw_rate_radps)]),
            np.array([_scalar(sp.roll_rad)]),
            np.array([_scalar(sp.pitch_rad)]),
            np.array([_scalar(sp.thrust_frac)]),
            _TRUE if sp.idle else _FALSE,
        )

    @classmethod
    def of(cls, setpoints: Sequence[Setpoint]) -> SetpointBatch:
        rows = [cls.one(sp) for sp in setpoints]
        if len(rows) == 1:
            return rows[0]
        return cls(*(np.concatenate([getattr(r, f.name) for r in rows]) for f in fields(cls)))

    @classmethod
    def make(
        cls,
        n: int,
        *,
        pos_ned_m: np.ndarray | None = None,
        vel_ned_mps: np.ndarray | None = None,
        accel_ned_mps2: np.ndarray | None = None,
        yaw_rad: np.ndarray | float | None = None,
        yaw_rate_radps: np.ndarray | float | None = None,
        roll_rad: np.ndarray | float | None = None,
        pitch_rad: np.ndarray | float | None = None,
        thrust_frac: np.ndarray | float | None = None,
        idle: np.ndarray | bool = False,
    ) -> SetpointBatch:
        """N setpoints from arrays (broadcast to (N, 3) / (N,)); a field left out is not set.
        E.g. the waypoint task: make(n, pos_ned_m=goals, yaw_rad=headings); the velocity task:
        make(n, vel_ned_mps=velocities, yaw_rad=headings)."""

        def vec(v: np.ndarray | None) -> np.ndarray:
            shape = (n, 3)
            return np.full(shape, math.nan) if v is None else _broadcast(v, shape)

        def col(v: np.ndarray | float | None) -> np.ndarray:
            return np.full(n, math.nan) if v is None else _broadcast(v, (n,))

        return cls(
            vec(pos_ned_m),
            vec(vel_ned_mps),
            vec(accel_ned_mps2),
            col(yaw_rad),
            col(yaw_rate_radps),
            col(roll_rad),
            col(pitch_rad),
            col(thrust_frac),
            np.broadcast_to(np.asarray(idle, dtype=bool), (n,)).copy(),
        )


def _broadcast(v: np.ndarray | float, shape: tuple[int, ...]) -> np.ndarray:
    try:
        return np.broadcast_to(np.asarray(v, dtype=float), shape).copy()
    except ValueError:
        raise ValueError(f"setpoint array of shape {np.shape(v)} does not fit {shape}") from None
