"""Arena NED <-> WGS-84 through a configured geodetic origin.

The arena's NED origin (floor centre) sits at a configured latitude, longitude and altitude.
Positions go through earth-centred, earth-fixed (ECEF) coordinates exactly, with no flat-earth
approximation: GLOBAL_POSITION_INT, missions and setpoints in lat/lon round-trip to well below a
micrometre anywhere in the arena and stay right kilometres beyond it. Both sides use this one
conversion (the vehicle for its MAVLink fields, the GCS for what it sends and draws, the
simulator for its truth), so they cannot disagree.

Angles in degrees at the boundary (what the MAVLink fields hold), metres everywhere. Altitudes
are taken as heights above the ellipsoid; MAVLink's AMSL fields carry them as given (indoors the
geoid's offset does not matter, consistency does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightcore.constants import WGS84_FLATTENING, WGS84_SEMI_MAJOR_AXIS_M

_A_M = WGS84_SEMI_MAJOR_AXIS_M
_E2 = WGS84_FLATTENING * (2.0 - WGS84_FLATTENING)  # first eccentricity squared
_B_M = _A_M * (1.0 - WGS84_FLATTENING)  # semi-minor axis
_EP2 = (_A_M**2 - _B_M**2) / _B_M**2  # second eccentricity squared
# A local tangent plane needs a defined north: refuse origins this close to a pole.
MAX_ORIGIN_LAT_DEG = 89.9


def radii_of_curvature_m(lat_deg: float) -> tuple[float, float]:
    """(meridian, prime vertical) radii of curvature of the ellipsoid at latitude lat_deg."""
    s = math.sin(math.radians(lat_deg))
    w2 = 1.0 - _E2 * s * s
    return _A_M * (1.0 - _E2) / (w2 * math.sqrt(w2)), _A_M / math.sqrt(w2)


def ecef_from_geodetic(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """ECEF x, y, z (m) of a point at lat_deg, lon_deg and alt_m above the ellipsoid."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = _A_M / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
    return (
        (n + alt_m) * math.cos(lat) * math.cos(lon),
        (n + alt_m) * math.cos(lat) * math.sin(lon),
        (n * (1.0 - _E2) + alt_m) * math.sin(lat),
    )


def geodetic_from_ecef(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m above the ellipsoid) of an ECEF point away from the poles."""
    lon = math.atan2(y_m, x_m)
    p = math.hypot(x_m, y_m)
    # Bowring's closed form is within a few micrometres near the surface; three fixed-point
    # steps make it exact to rounding.
    theta = math.atan2(z_m * _A_M, p * _B_M)
    lat = math.atan2(
        z_m + _EP2 * _B_M * math.sin(theta) ** 3, p - _E2 * _A_M * math.cos(theta) ** 3
    )
    for _ in range(3):
        n = _A_M / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
        lat = math.atan2(z_m + _E2 * n * math.sin(lat), p)
    n = _A_M / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
    return math.degrees(lat), math.degrees(lon), p / math.cos(lat) - n


def _finite_vector(value: object, what: str) -> tuple[float, float, float]:
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{what} {value!r} must be 3 finite numbers")
    return float(v[0]), float(v[1]), float(v[2])


@dataclass(frozen=True, slots=True)
class GeodeticOrigin:
    """Where the arena's NED origin is on the WGS-84 ellipsoid.

    lat_deg, lon_deg: degrees; alt_m: metres above the ellipsoid. Equal origins compare equal
    (the cached ECEF frame below is derived, not compared).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    # The origin's ECEF position and the rows of R_ned_ecef, computed once.
    _ecef_m: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _r_ned_ecef: tuple[tuple[float, float, float], ...] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        for name, value, limit in (
            ("lat_deg", self.lat_deg, 90.0),
            ("lon_deg", self.lon_deg, 180.0),
            ("alt_m", self.alt_m, 1.0e5),
        ):
            if not math.isfinite(value) or abs(value) > limit:
                raise ValueError(f"geodetic origin {name}={value} outside +-{limit:g}")
        if abs(self.lat_deg) > MAX_ORIGIN_LAT_DEG:
            raise ValueError("geodetic origin too close to a pole for a local tangent plane")
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        object.__setattr__(
            self, "_ecef_m", ecef_from_geodetic(self.lat_deg, self.lon_deg, self.alt_m)
        )
        object.__setattr__(
            self,
            "_r_ned_ecef",
            ((-sl * co, -sl * so, cl), (-so, co, 0.0), (-cl * co, -cl * so, -sl)),
        )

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

    def to_geodetic(self, pos_ned_m: object) -> tuple[float, float, float]:
        """Arena NED (m, 3 numbers) -> (lat_deg, lon_deg, alt_m above the ellipsoid)."""
        n, e, d = _finite_vector(pos_ned_m, "position")
        rn, re, rd = self._r_ned_ecef
        x0, y0, z0 = self._ecef_m
        return geodetic_from_ecef(
            x0 + rn[0] * n + re[0] * e + rd[0] * d,
            y0 + rn[1] * n + re[1] * e + rd[1] * d,
            z0 + rn[2] * n + re[2] * e + rd[2] * d,
        )

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """(lat_deg, lon_deg, alt_m above the ellipsoid) -> arena NED (m, shape (3,))."""
        lat, lon, alt = _finite_vector((lat_deg, lon_deg, alt_m), "lat, lon, alt")
        if abs(lat) > 90.0 or abs(lon) > 180.0:
            raise ValueError(f"lat/lon {lat_deg}, {lon_deg} out of range")
        x, y, z = ecef_from_geodetic(lat, lon, alt)
        x0, y0, z0 = self._ecef_m
        dx, dy, dz = x - x0, y - y0, z - z0
        return np.array([r[0] * dx + r[1] * dy + r[2] * dz for r in self._r_ned_ecef])

    def tangent_scale_m(self) -> tuple[float, float]:
        """(metres north per radian of latitude, metres east per radian of longitude) at the
        origin: the first-order map NED ~ (dlat * north, dlon * east, -dalt). A caller that
        converts every physics step (the simulator's truth) may use it inside the arena, where
        it stays within a few micrometres of to_ned (the ellipsoid falls away from the tangent
        plane by d^2 / 2R, under 3 um at 6 m)."""
        meridian_m, prime_vertical_m = radii_of_curvature_m(self.lat_deg)
        return (
            meridian_m + self.alt_m,
            (prime_vertical_m + self.alt_m) * math.cos(math.radians(self.lat_deg)),
        )
