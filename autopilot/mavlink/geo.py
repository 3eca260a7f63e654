"""Arena NED <-> WGS84 through a configured geodetic origin (a local tangent plane).

The arena's NED origin (floor centre) sits at a configured latitude, longitude and WGS84 altitude.
Positions go through ECEF exactly (no flat-earth approximation), so GLOBAL_POSITION_INT and
missions in lat/lon round-trip to well below a millimetre anywhere in the arena and stay right far
beyond it. Angles in degrees at the boundary (that is what the message fields hold), metres
everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# WGS84 ellipsoid
_A_M = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)
_B_M = _A_M * (1.0 - _F)
_EP2 = (_A_M**2 - _B_M**2) / _B_M**2


def _ecef_from_geodetic(lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = _A_M / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
    return np.array(
        [
            (n + alt_m) * math.cos(lat) * math.cos(lon),
            (n + alt_m) * math.cos(lat) * math.sin(lon),
            (n * (1.0 - _E2) + alt_m) * math.sin(lat),
        ]
    )


def _geodetic_from_ecef(xyz: np.ndarray) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in xyz)
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    # Bowring's closed form is already within a few micrometres near the surface; the fixed-point
    # steps make it exact to rounding.
    theta = math.atan2(z * _A_M, p * _B_M)
    lat = math.atan2(z + _EP2 * _B_M * math.sin(theta) ** 3, p - _E2 * _A_M * math.cos(theta) ** 3)
    for _ in range(3):
        n = _A_M / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
        lat = math.atan2(z + _E2 * n * math.sin(lat), p)
    n = _A_M / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
    # The origin is refused near the poles, so cos(lat) is never tiny here.
    alt = p / math.cos(lat) - n
    return math.degrees(lat), math.degrees(lon), alt


@dataclass(frozen=True, slots=True)
class GeodeticOrigin:
    """Where the arena's NED origin is on the WGS84 ellipsoid.

    lat_deg, lon_deg: degrees; alt_m: metres above the WGS84 ellipsoid (MAVLink's AMSL fields carry
    it as given; indoors the difference to the geoid does not matter, consistency does).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        for name, value, limit in (
            ("lat_deg", self.lat_deg, 90.0),
            ("lon_deg", self.lon_deg, 180.0),
            ("alt_m", self.alt_m, 1.0e5),
        ):
            if not math.isfinite(value) or abs(value) > limit:
                raise ValueError(f"geodetic origin {name}={value} outside +-{limit:g}")
        if abs(self.lat_deg) > 89.9:
            raise ValueError("geodetic origin too close to a pole for a local tangent plane")

    @classmethod
    def parse(cls, text: str) -> GeodeticOrigin:
        """'LAT,LON,ALT' (degrees, degrees, metres)."""
        parts = text.split(",")
        if len(parts) != 3:
            raise ValueError(f"origin {text!r}: expected LAT,LON,ALT")
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"origin {text!r}: LAT,LON,ALT must be numbers") from None
        return cls(lat, lon, alt)

    def _rotation_ecef_from_ned(self) -> np.ndarray:
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        north = np.array([-sl * co, -sl * so, cl])
        east = np.array([-so, co, 0.0])
        down = np.array([-cl * co, -cl * so, -sl])
        return np.column_stack([north, east, down])

    def to_geodetic(self, pos_ned_m: np.ndarray) -> tuple[float, float, float]:
        """Arena NED (m, shape (3,)) -> (lat_deg, lon_deg, alt_m above the ellipsoid)."""
        pos = np.asarray(pos_ned_m, dtype=float).reshape(3)
        if not np.all(np.isfinite(pos)):
            raise ValueError(f"position {pos} is not finite")
        ecef = _ecef_from_geodetic(self.lat_deg, self.lon_deg, self.alt_m)
        return _geodetic_from_ecef(ecef + self._rotation_ecef_from_ned() @ pos)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """(lat_deg, lon_deg, alt_m above the ellipsoid) -> arena NED (m, shape (3,))."""
        for name, value in (("lat", lat_deg), ("lon", lon_deg), ("alt", alt_m)):
            if not math.isfinite(value):
                raise ValueError(f"{name}={value} is not finite")
        if abs(lat_deg) > 90.0 or abs(lon_deg) > 180.0:
            raise ValueError(f"lat/lon {lat_deg}, {lon_deg} out of range")
        d = _ecef_from_geodetic(lat_deg, lon_deg, alt_m) - _ecef_from_geodetic(
            self.lat_deg, self.lon_deg, self.alt_m
        )
        return self._rotation_ecef_from_ned().T @ d
