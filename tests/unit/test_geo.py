"""Arena NED <-> WGS84 through the geodetic origin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.mavlink.geo import GeodeticOrigin

pytestmark = pytest.mark.unit

ZURICH = GeodeticOrigin(47.3977, 8.5456, 488.0)


def test_origin_maps_to_zero() -> None:
    lat, lon, alt = ZURICH.to_geodetic(np.zeros(3))
    assert lat == pytest.approx(47.3977, abs=1e-12)
    assert lon == pytest.approx(8.5456, abs=1e-12)
    assert alt == pytest.approx(488.0, abs=1e-6)
    assert np.allclose(ZURICH.to_ned(47.3977, 8.5456, 488.0), 0.0, atol=1e-6)


@pytest.mark.parametrize(
    "origin",
    [
        ZURICH,
        GeodeticOrigin(0.0, 0.0, 0.0),
        GeodeticOrigin(-33.9, 151.2, 10.0),
        GeodeticOrigin(69.6, -179.99, -20.0),
    ],
)
def test_round_trip_in_and_beyond_the_arena(origin: GeodeticOrigin) -> None:
    rng = np.random.default_rng(4)
    for pos in rng.uniform([-2000, -2000, -500], [2000, 2000, 10], size=(50, 3)):
        back = origin.to_ned(*origin.to_geodetic(pos))
        assert np.allclose(back, pos, atol=1e-6), (pos, back)


def test_one_metre_north_is_the_meridian_arc() -> None:
    # Meridian (M) and prime-vertical (N) radii of curvature, M = a(1-e2)/(1-e2 sin^2 lat)^1.5:
    # an independent check of scale.
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    lat = math.radians(ZURICH.lat_deg)
    m_radius = a * (1 - e2) / (1 - e2 * math.sin(lat) ** 2) ** 1.5
    n_radius = a / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    # The origin is 488 m above the ellipsoid: arcs there are on radii longer by that much.
    m_radius += ZURICH.alt_m
    n_radius += ZURICH.alt_m
    lat2, lon2, alt2 = ZURICH.to_geodetic(np.array([10.0, 0.0, 0.0]))
    assert math.radians(lat2 - ZURICH.lat_deg) * m_radius == pytest.approx(10.0, abs=1e-5)
    assert lon2 == pytest.approx(ZURICH.lon_deg, abs=1e-12)
    # Leaving the tangent plane by 10 m drops below it by about d^2 / 2R.
    assert alt2 - ZURICH.alt_m == pytest.approx(100 / (2 * m_radius), rel=1e-2)
    _lat3, lon3, _ = ZURICH.to_geodetic(np.array([0.0, 10.0, 0.0]))
    east_m = math.radians(lon3 - ZURICH.lon_deg) * n_radius * math.cos(lat)
    assert east_m == pytest.approx(10.0, abs=1e-5)
    assert ZURICH.to_geodetic(np.array([0.0, 0.0, -3.0]))[2] == pytest.approx(491.0, abs=1e-6)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError):
        GeodeticOrigin(91.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        GeodeticOrigin(float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError):
        ZURICH.to_geodetic(np.array([float("nan"), 0.0, 0.0]))
    with pytest.raises(ValueError):
        ZURICH.to_ned(47.0, 200.0, 0.0)
    with pytest.raises(ValueError):
        GeodeticOrigin.parse("47.1,8.5")
    assert GeodeticOrigin.parse("47.1, 8.5, 400") == GeodeticOrigin(47.1, 8.5, 400.0)
