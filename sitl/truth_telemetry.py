"""SITL ground truth for ground stations: HIL_STATE_QUATERNION per vehicle, sent by the world.

The MAVLink contract has the vehicle send HIL_STATE_QUATERNION in SITL only. The truth must never
reach the autopilot's estimator or controller, so it does not pass through the autopilot at all:
the world sends it under the vehicle's system id as the vehicle's board (component
MAV_COMP_ID_PERIPHERAL, the identity the simulated MCU already has on the HAL link), straight to
the ground-station ports. A GCS sees it as part of that system, next to the estimate from
component 1; nothing in the autopilot process can read it (docs/architecture.md, section 5).

Pure: `packets(t_us, truths)` gives what is due at t_us. It runs on the 50 ms grid of sim time on
which the vehicle streams LOCAL_POSITION_NED and ATTITUDE_QUATERNION at their default 20 Hz, so a
ground station can pair truth and estimate of the same instant.

Latitude and longitude go through the vehicles' configured geodetic origin (`--origin`, else the
autopilot's default); MAVLink's 1e-7 degree carries them to about 1 cm, its mm altitude to 1 mm.
An origin changed at run time (SET_GPS_GLOBAL_ORIGIN) shows as an offset of the truth.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import dialect
from autopilot.mavlink import units
from dialect import mavlink
from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.geodesy import GeodeticOrigin
from sitl.truth import TruthState

TRUTH_COMPONENT = mavlink.MAV_COMP_ID_PERIPHERAL
TRUTH_PERIOD_US = 50_000  # 20 Hz, LOCAL_POSITION_NED's default period and grid


def _mg_from_mps2(a_mps2: float) -> int:
    return round(min(max(a_mps2 / STANDARD_GRAVITY_MPS2 * 1000.0, -32768), 32767))


class TruthTelemetry:
    """HIL_STATE_QUATERNION packets for each vehicle, every period_us of sim time."""

    def __init__(
        self, origin: GeodeticOrigin, sysids: Iterable[int], period_us: int = TRUTH_PERIOD_US
    ) -> None:
        if period_us <= 0:
            raise ValueError(f"truth period {period_us} us must be positive")
        self.origin = origin
        self.period_us = period_us
        self._codecs = {i: dialect.codec(i, TRUTH_COMPONENT) for i in sysids}
        self.next_us = 0

    def due(self, t_us: int) -> bool:
        """Whether t_us is at or past the next grid instant (truths are wanted)."""
        return t_us >= self.next_us

    def packets(self, t_us: int, truths: Mapping[int, TruthState]) -> list[bytes]:
        """The packets due at t_us (none between grid instants); one per vehicle when due."""
        if not self.due(t_us):
            return []
        self.next_us = (t_us // self.period_us + 1) * self.period_us
        return [
            self.encode(codec, truths[sysid])
            for sysid, codec in self._codecs.items()
            if sysid in truths
        ]

    def encode(self, codec: mavlink.MAVLink, truth: TruthState) -> bytes:
        lat, lon, alt = self.origin.to_geodetic(truth.pos_ned_m)
        v, w, a = truth.vel_ned_mps, truth.omega_frd_radps, truth.accel_frd_mps2
        speed_cmps = units.cm_from_m(float((v[0] ** 2 + v[1] ** 2 + v[2] ** 2) ** 0.5))
        msg = codec.hil_state_quaternion_encode(
            int(truth.t_us),
            [float(c) for c in truth.q_ned_frd],
            float(w[0]),
            float(w[1]),
            float(w[2]),
            units.deg_e7_from_deg(lat),
            units.deg_e7_from_deg(lon),
            units.mm_from_m(alt),
            units.cmps_from_mps(float(v[0])),
            units.cmps_from_mps(float(v[1])),
            units.cmps_from_mps(float(v[2])),
            speed_cmps,  # still air indoors: airspeed is the ground speed
            speed_cmps,
            _mg_from_mps2(float(a[0])),
            _mg_from_mps2(float(a[1])),
            _mg_from_mps2(float(a[2])),
        )
        return bytes(msg.pack(codec))
