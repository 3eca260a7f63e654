"""Small offsets on the WGS84 ellipsoid, for building and checking lat/lon missions in tests.

Written here on purpose rather than imported from the vehicle or the GCS: a test that converted
with the vehicle's own code could not catch a wrong conversion. Over a 12 m arena the tangent-plane
approximation used below errs by micrometres.
"""

from __future__ import annotations

import math

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


def _radii_m(lat_deg: float) -> tuple[float, float]:
    """(meridian radius, prime-vertical radius) in metres at latitude `lat_deg`."""
    s = math.sin(math.radians(lat_deg))
    w = 1.0 - WGS84_E2 * s * s
    return WGS84_A_M * (1.0 - WGS84_E2) / w**1.5, WGS84_A_M / math.sqrt(w)


def offset_deg(
    lat_deg: float, lon_deg: float, north_m: float, east_m: float
) -> tuple[float, float]:
    """(lat_deg, lon_deg) of the point `north_m`, `east_m` from (lat_deg, lon_deg)."""
    m, n = _radii_m(lat_deg)
    return (
        lat_deg + math.degrees(north_m / m),
        lon_deg + math.degrees(east_m / (n * math.cos(math.radians(lat_deg)))),
    )


def offset_m(
    lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float
) -> tuple[float, float]:
    """(north_m, east_m) of (lat_deg, lon_deg) from (lat0_deg, lon0_deg); inverse of offset_deg."""
    m, n = _radii_m(lat0_deg)
    return (
        math.radians(lat_deg - lat0_deg) * m,
        math.radians(lon_deg - lon0_deg) * n * math.cos(math.radians(lat0_deg)),
    )
