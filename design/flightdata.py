"""Flight data for identification: what the vehicle's own flight log holds, as arrays.

A `FlightData` is one continuous flight at the control rate: the estimate (position, velocity,
attitude, body rates) and the demands the controller gave the mixer. It comes from a flight log
(autopilot/flightlog, the `nav` and `demand` records) or is made directly (tests, simulations).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.rotation import quat_to_rotmat

MIN_FLIGHT_S = 5.0  # a shorter log cannot show the dynamics at the 2 s horizon
# Least standard deviation of each demand (DEMAND_NAMES order) for the axis to count as excited:
# well above what the baseline controller's own corrections give in a quiet hover.
MIN_EXCITATION = (0.02, 0.01, 0.02, 0.02)


class FlightDataError(ValueError):
    """A log that cannot be used for identification; the text names what is missing."""


@dataclass
class FlightData:
    """t_s (T,), pos_ned_m (T, 3), vel_ned_mps (T, 3), q_ned_frd (T, 4), omega_frd_radps (T, 3),
    demand (T, 4) in DEMAND_NAMES order, at a constant step dt_s."""

    t_s: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_ned_frd: np.ndarray
    omega_frd_radps: np.ndarray
    demand: np.ndarray
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def dt_s(self) -> float:
        return float(np.median(np.diff(self.t_s)))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) > 1 else 0.0

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def vel_frd_mps(self) -> np.ndarray:
        return np.einsum("tji,tj->ti", quat_to_rotmat(self.q_ned_frd), self.vel_ned_mps)

    def slice(self, start: int, stop: int) -> FlightData:
        return FlightData(
            self.t_s[start:stop],
            self.pos_ned_m[start:stop],
            self.vel_ned_mps[start:stop],
            self.q_ned_frd[start:stop],
            self.omega_frd_radps[start:stop],
            self.demand[start:stop],
            self.source,
            self.meta,
        )

    def check(self, axes: tuple[str, ...] | None = None) -> None:
        """Raise FlightDataError when too short or when an axis lacks excitation."""
        from design.model import DEMAND_NAMES

        name = self.source or "flight data"
        if len(self) < 3 or self.duration_s < MIN_FLIGHT_S:
            raise FlightDataError(
                f"{name}: too short ({self.duration_s:.1f} s); identification needs at least "
                f"{MIN_FLIGHT_S:.0f} s of flight"
            )
        arrays = (
            self.pos_ned_m,
            self.vel_ned_mps,
            self.q_ned_frd,
            self.omega_frd_radps,
            self.demand,
        )
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise FlightDataError(f"{name}: non-finite samples in the estimate or demands")
        std = self.demand.std(axis=0)
        lacking = [
            f"{n} (std {s:.3g} < {m})"
            for n, s, m in zip(DEMAND_NAMES, std, MIN_EXCITATION, strict=True)
            if s < m and (axes is None or n in axes)
        ]
        if lacking:
            raise FlightDataError(f"{name}: no excitation on {', '.join(lacking)}")


def load_flight_log(path: Path | str) -> FlightData:
    """The armed, airborne part of a flight log as FlightData.

    Needs the `nav` and `demand` records (the vehicle writes `demand` each step its controller
    hands the mixer one). Raises FlightDataError naming what is missing."""
    from autopilot.flightlog import read_flight_log
    from autopilot.flightlog.reader import FlightLogError

    path = Path(path)
    if not path.is_file():
        raise FlightDataError(f"{path}: no such flight log")
    try:
        log = read_flight_log(path)
    except (FlightLogError, OSError) as exc:
        raise FlightDataError(f"{path}: not a flight log ({exc})") from exc
    if "demand" not in log.records or len(log["demand"]) == 0:
        raise FlightDataError(f"{path}: the log has no demand records (controller demands)")
    nav, dem = log["nav"], log["demand"]
    if len(nav) == 0:
        raise FlightDataError(f"{path}: the log has no nav records (the estimate)")
    # Join on the autopilot time stamp: both are written in the same step.
    common, i_nav, i_dem = np.intersect1d(nav["t_us"], dem["t_us"], return_indices=True)
    nav, dem = nav[i_nav], dem[i_dem]
    meta = dict(log.meta)
    data = FlightData(
        t_s=common * 1e-6,
        pos_ned_m=nav["pos_ned_m"].astype(float),
        vel_ned_mps=nav["vel_ned_mps"].astype(float),
        q_ned_frd=nav["q_ned_frd"].astype(float),
        omega_frd_radps=nav["omega_frd_radps"].astype(float),
        demand=np.stack(
            [dem["collective"], dem["yaw"], dem["servo_roll"], dem["servo_pitch"]], axis=-1
        ).astype(float),
        source=str(path),
        meta=meta,
    )
    return data
