"""Arena NED <-> geodetic conversion around a geodetic origin (the vehicle's GPS_GLOBAL_ORIGIN).

A local tangent plane on the WGS-84 ellipsoid: exact enough (well under a millimetre) over a 12 m
arena, and the same convention PX4's map projection uses at this scale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True, slots=True)
class GeodeticOrigin:
    """lat_deg, lon_deg in degrees (WGS-84); alt_m metres above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat_deg <= 90.0) or not (-180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"origin out of range: lat {self.lat_deg} lon {self.lon_deg}")

    def _radii_m(self) -> tuple[float, float]:
        """(meridian radius, prime-vertical radius) at the origin's latitude, metres."""
        s = math.sin(math.radians(self.lat_deg))
        w = math.sqrt(1.0 - _WGS84_E2 * s * s)
        return _WGS84_A_M * (1.0 - _WGS84_E2) / w**3, _WGS84_A_M / w

    def ned_from_geodetic(
        self, lat_deg: float, lon_deg: float, alt_m: float
    ) -> tuple[float, float, float]:
        """Arena NED metres of a geodetic point (alt_m above mean sea level)."""
        r_m, r_n = self._radii_m()
        north_m = math.radians(lat_deg - self.lat_deg) * r_m
        east_m = math.radians(lon_deg - self.lon_deg) * r_n * math.cos(math.radians(self.lat_deg))
        return north_m, east_m, self.alt_m - alt_m

    def geodetic_from_ned(
        self, north_m: float, east_m: float, down_m: float
    ) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of an arena NED point in metres."""
        r_m, r_n = self._radii_m()
        lat_deg = self.lat_deg + math.degrees(north_m / r_m)
        lon_deg = self.lon_deg + math.degrees(east_m / (r_n * math.cos(math.radians(self.lat_deg))))
        return lat_deg, lon_deg, self.alt_m - down_m
