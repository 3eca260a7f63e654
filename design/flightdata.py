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

from flightcore.rotation import quat_to_rotmat

MIN_FLIGHT_S = 5.0  # a shorter log cannot show the dynamics at the 2 s horizon
# Least spread of each demand (DEMAND_NAMES order; half the 1..99 % percentile range) for the
# axis to count as excited: well above what the baseline's own corrections give in a quiet hover.
MIN_EXCITATION = (0.03, 0.02, 0.03, 0.03)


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
        lo, hi = np.percentile(self.demand, [1.0, 99.0], axis=0)
        spread = 0.5 * (hi - lo)
        lacking = [
            f"{n} (spread {s:.3g} < {m})"
            for n, s, m in zip(DEMAND_NAMES, spread, MIN_EXCITATION, strict=True)
            if s < m and (axes is None or n in axes)
        ]
        if lacking:
            raise FlightDataError(f"{name}: no excitation on {', '.join(lacking)}")


AIRBORNE_ALT_M = 0.5  # above the first estimate: clear of the ground effect and the skids


def load_flight_log(path: Path | str) -> FlightData:
    """The longest airborne stretch of a flight log as FlightData.

    Uses the `nav` records (the estimate) and the `actuators` records, from which the demands
    are recovered with the mixer parameters in the log's header (design.mixer_inverse). Raises
    FlightDataError naming what is missing."""
    from autopilot.flightlog import read_flight_log
    from autopilot.flightlog.reader import FlightLogError
    from design.mixer_inverse import MIXER_PARAM_NAMES, demands_of_airframe

    path = Path(path)
    if not path.is_file():
        raise FlightDataError(f"{path}: no such flight log")
    try:
        log = read_flight_log(path)
    except (FlightLogError, OSError) as exc:
        raise FlightDataError(f"{path}: not a flight log ({exc})") from exc
    for needed in ("nav", "actuators"):
        if needed not in log.records or len(log[needed]) == 0:
            raise FlightDataError(f"{path}: the log has no {needed} records")
    from autopilot.control.mixers import airframe as airframe_of

    try:  # every parameter is in the header; CA_AIRFRAME's default is the coax
        airframe = airframe_of(log.params.get("CA_AIRFRAME", 0.0)).name
    except ValueError as exc:
        raise FlightDataError(f"{path}: {exc}") from None
    missing = [n for n in MIXER_PARAM_NAMES.get(airframe, ()) if n not in log.params]
    if missing or airframe not in MIXER_PARAM_NAMES:
        raise FlightDataError(
            f"{path}: the log header lacks the {airframe} mixer parameters {missing}"
        )
    act = log["actuators"]
    demand = demands_of_airframe(
        airframe, act["t_us"], act["motor_upper"], act["motor_lower"], act["servo_roll"],
        act["servo_pitch"], log.params,
    )  # fmt: skip
    nav = log["nav"]
    # Both are written in the same control step: join on the autopilot time stamp.
    common, i_nav, i_act = np.intersect1d(nav["t_us"], act["t_us"], return_indices=True)
    nav, demand = nav[i_nav], demand[i_act]
    pos = nav["pos_ned_m"].astype(float)
    alt = -(pos[:, 2] - pos[0, 2])
    flying = (alt > AIRBORNE_ALT_M) & np.all(np.isfinite(demand), axis=1)
    start, stop = _longest_run(flying)
    if stop - start < 3:
        raise FlightDataError(f"{path}: the vehicle never flew {AIRBORNE_ALT_M} m above its start")
    sl = slice(start, stop)
    return FlightData(
        t_s=common[sl] * 1e-6,
        pos_ned_m=pos[sl],
        vel_ned_mps=nav["vel_ned_mps"][sl].astype(float),
        q_ned_frd=nav["q_ned_frd"][sl].astype(float),
        omega_frd_radps=nav["omega_frd_radps"][sl].astype(float),
        demand=demand[sl],
        source=str(path),
        meta=dict(log.meta),
    )


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """[start, stop) of the longest stretch of True."""
    best, start = (0, 0), None
    for k, m in enumerate(np.append(mask, False)):
        if m and start is None:
            start = k
        elif not m and start is not None:
            if k - start > best[1] - best[0]:
                best = (start, k)
            start = None
    return best
