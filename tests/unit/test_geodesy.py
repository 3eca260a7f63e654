"""Arena NED <-> WGS-84 through the geodetic origin (flightcore.geodesy): round trips, published
figures of the ellipsoid, and agreement with the tangent-plane conversions it replaced."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightcore.geodesy import (
    GeodeticOrigin,
    ecef_from_geodetic,
    geodetic_from_ecef,
    radii_of_curvature_m,
)

pytestmark = pytest.mark.unit

ZURICH = GeodeticOrigin(47.3977, 8.5456, 488.0)
SYDNEY = GeodeticOrigin(-33.9, 151.2, 10.0)


def test_origin_maps_to_zero() -> None:
    lat, lon, alt = ZURICH.to_geodetic(np.zeros(3))
    assert lat == pytest.approx(47.3977, abs=1e-12)
    assert lon == pytest.approx(8.5456, abs=1e-12)
    assert alt == pytest.approx(488.0, abs=1e-6)
    assert np.allclose(ZURICH.to_ned(47.3977, 8.5456, 488.0), 0.0, atol=1e-6)


@pytest.mark.parametrize(
    "origin",
    [ZURICH, GeodeticOrigin(0.0, 0.0, 0.0), SYDNEY, GeodeticOrigin(69.6, -179.99, -20.0)],
)
def test_round_trip_in_and_beyond_the_arena(origin: GeodeticOrigin) -> None:
    rng = np.random.default_rng(4)
    for pos in rng.uniform([-2000, -2000, -500], [2000, 2000, 10], size=(50, 3)):
        back = origin.to_ned(*origin.to_geodetic(pos))
        assert np.allclose(back, pos, atol=1e-6), (pos, back)
    # ECEF coordinates are ~6.4e6 m: their rounding (~1e-9 m) bounds the altitude's round trip.
    for lat, lon, alt in rng.uniform([-80, -180, -100], [80, 180, 1e4], size=(50, 3)):
        lat2, lon2, alt2 = geodetic_from_ecef(*ecef_from_geodetic(lat, lon, alt))
        assert (lat2, lon2) == pytest.approx((lat, lon), abs=1e-12)
        assert alt2 == pytest.approx(alt, abs=1e-8)


def test_published_points_of_the_ellipsoid() -> None:
    # WGS-84 (NIMA TR8350.2): a = 6378137 m, b = 6356752.3142 m; the meridian radius at the
    # equator a(1 - e^2) = 6335439.327 m and the polar radius of curvature a / sqrt(1 - e^2) =
    # 6399593.626 m. Figures from the standard, not from the formulas under test.
    assert ecef_from_geodetic(0.0, 0.0, 0.0) == pytest.approx((6378137.0, 0.0, 0.0), abs=1e-6)
    assert ecef_from_geodetic(0.0, 90.0, 100.0) == pytest.approx((0.0, 6378237.0, 0.0), abs=1e-6)
    assert ecef_from_geodetic(90.0, 0.0, 0.0) == pytest.approx((0.0, 0.0, 6356752.3142), abs=1e-4)
    assert radii_of_curvature_m(0.0) == pytest.approx((6335439.327, 6378137.0), abs=1e-3)
    assert radii_of_curvature_m(90.0) == pytest.approx((6399593.626, 6399593.626), abs=1e-3)
    # 1e-4 degree of latitude north of a point on the equator is that arc of the meridian.
    north_m = GeodeticOrigin(0.0, 30.0, 0.0).to_ned(1e-4, 30.0, 0.0)[0]
    assert north_m == pytest.approx(6335439.327 * math.radians(1e-4), abs=1e-6)


def test_one_metre_north_is_the_meridian_arc() -> None:
    # The origin is 488 m above the ellipsoid: arcs there are on radii longer by that much.
    m_radius, n_radius = radii_of_curvature_m(ZURICH.lat_deg)
    m_radius += ZURICH.alt_m
    n_radius += ZURICH.alt_m
    lat2, lon2, alt2 = ZURICH.to_geodetic(np.array([10.0, 0.0, 0.0]))
    assert math.radians(lat2 - ZURICH.lat_deg) * m_radius == pytest.approx(10.0, abs=1e-5)
    assert lon2 == pytest.approx(ZURICH.lon_deg, abs=1e-12)
    # Leaving the tangent plane by 10 m drops below it by about d^2 / 2R.
    assert alt2 - ZURICH.alt_m == pytest.approx(100 / (2 * m_radius), rel=1e-2)
    _lat3, lon3, _ = ZURICH.to_geodetic(np.array([0.0, 10.0, 0.0]))
    east_m = math.radians(lon3 - ZURICH.lon_deg) * n_radius * math.cos(math.radians(47.3977))
    assert east_m == pytest.approx(10.0, abs=1e-5)
    assert ZURICH.to_geodetic(np.array([0.0, 0.0, -3.0]))[2] == pytest.approx(491.0, abs=1e-6)


# What the tangent-plane conversions this module replaced (gcs/geo.py, the interop tests' own
# offsets, sitl/airframe.py's truth mapping) gave, recorded before they were removed: arena NED
# -> (lat_deg, lon_deg, alt_m). They took the radii of curvature on the ellipsoid, not at the
# origin's height, so they were short by h / R: 0.46 mm at 6 m for Zurich's 488 m, 10 um for
# Sydney's 10 m. Within that (plus the d^2 / 2R the plane ignores) the exact conversion agrees.
REPLACED_TANGENT_PLANE = [
    (ZURICH, (6.0, 0.0, -3.0), (47.397753967222506, 8.5456, 491.0)),
    (ZURICH, (0.0, -6.0, -1.5), (47.3977, 8.54552051906665, 489.5)),
    (ZURICH, (4.2, 4.2, 0.0), (47.39773777705575, 8.545655636653345, 488.0)),
    (ZURICH, (-5.5, 2.0, -6.0), (47.397650530046036, 8.54562649364445, 494.0)),
    (SYDNEY, (6.0, 0.0, -3.0), (-33.899945907243335, 151.2, 13.0)),
    (SYDNEY, (0.0, -6.0, -1.5), (-33.9, 151.1999351301578, 11.5)),
    (SYDNEY, (4.2, 4.2, 0.0), (-33.89996213507033, 151.20004540888954, 10.0)),
    (SYDNEY, (-5.5, 2.0, -6.0), (-33.90004958502694, 151.20002162328072, 16.0)),
]


@pytest.mark.parametrize("origin, ned, old", REPLACED_TANGENT_PLANE)
def test_agrees_with_the_replaced_tangent_plane(
    origin: GeodeticOrigin, ned: tuple[float, float, float], old: tuple[float, float, float]
) -> None:
    distance_m = math.hypot(ned[0], ned[1])
    earth_radius_m = 6.371e6
    # The bound the replaced approximation explains: its missing h / R scale and d^2 / 2R drop.
    bound_m = distance_m * abs(origin.alt_m) / earth_radius_m + distance_m**2 / earth_radius_m
    got = origin.to_ned(*old)
    assert np.abs(got - np.array(ned)).max() <= bound_m + 1e-9
    assert bound_m < 1e-3  # far below the mocap's error anywhere in the arena


def test_tangent_scale_is_the_first_order_map_inside_the_arena() -> None:
    # What the simulator's truth uses every physics step (sitl/airframe.py), at the arena floor.
    origin = GeodeticOrigin(47.3769, 8.5417, 0.0)
    north_per_rad, east_per_rad = origin.tangent_scale_m()
    rng = np.random.default_rng(7)
    for pos in rng.uniform([-6, -6, -6], [6, 6, 0], size=(50, 3)):
        lat, lon, alt = origin.to_geodetic(pos)
        first_order = (
            math.radians(lat - origin.lat_deg) * north_per_rad,
            math.radians(lon - origin.lon_deg) * east_per_rad,
            origin.alt_m - alt,
        )
        assert np.allclose(first_order, pos, atol=1e-5), (pos, first_order)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError):
        GeodeticOrigin(91.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        GeodeticOrigin(89.95, 0.0, 0.0)
    with pytest.raises(ValueError):
        GeodeticOrigin(float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError):
        ZURICH.to_geodetic(np.array([float("nan"), 0.0, 0.0]))
    with pytest.raises(ValueError):
        ZURICH.to_geodetic((1.0, 2.0))
    with pytest.raises(ValueError):
        ZURICH.to_ned(47.0, 200.0, 0.0)
    with pytest.raises(ValueError):
        GeodeticOrigin.parse("47.1,8.5")
    assert GeodeticOrigin.parse("47.1, 8.5, 400") == GeodeticOrigin(47.1, 8.5, 400.0)
    assert hash(GeodeticOrigin.parse("47.1, 8.5, 400")) == hash(GeodeticOrigin(47.1, 8.5, 400.0))
