"""The GCS's spread patterns and its keep-out check, by hand."""

from __future__ import annotations

import itertools
import math

import pytest

from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from gcs.files import MissionItem
from gcs.spread import conflict_text, conflicts, mission_points, pattern_offsets, spread_points

pytestmark = pytest.mark.unit


def test_patterns_by_hand() -> None:
    assert pattern_offsets("line", 3, 1.5) == [(0.0, -1.5, 0.0), (0.0, 0.0, 0.0), (0.0, 1.5, 0.0)]
    square = pattern_offsets("grid", 4, 2.0)
    assert sorted(square) == [
        (-1.0, -1.0, 0.0),
        (-1.0, 1.0, 0.0),
        (1.0, -1.0, 0.0),
        (1.0, 1.0, 0.0),
    ]
    circle = pattern_offsets("circle", 6, 1.5)
    for a, b in zip(circle, circle[1:] + circle[:1], strict=True):
        assert math.dist(a, b) == pytest.approx(1.5)  # neighbours on the circle 1.5 m apart
    assert math.hypot(*circle[0][:2]) == pytest.approx(1.5)  # a hexagon: radius = side
    for pattern in ("circle", "line", "grid"):
        pts = pattern_offsets(pattern, 5, 1.2)
        assert [sum(c) for c in zip(*pts, strict=True)] == pytest.approx([0, 0, 0], abs=1e-12)
        assert min(math.dist(a, b) for a, b in itertools.combinations(pts, 2)) >= 1.2 - 1e-9
    assert pattern_offsets("circle", 1) == [(0.0, 0.0, 0.0)]
    with pytest.raises(ValueError, match="pattern"):
        pattern_offsets("star", 3)
    with pytest.raises(ValueError, match="at least one"):
        pattern_offsets("line", 0)
    with pytest.raises(ValueError, match="positive"):
        pattern_offsets("line", 2, 0.0)


def test_spread_points_about_the_centre_by_id_or_by_where_they_are() -> None:
    pts = spread_points((1.0, 2.0, -1.5), [7, 3], "line", 2.0)
    assert pts == {3: (1.0, 1.0, -1.5), 7: (1.0, 3.0, -1.5)}  # no positions: by id
    here = {3: (0.0, 4.0, 0.0), 7: (0.0, 0.0, 0.0)}
    pts = spread_points((1.0, 2.0, -1.5), [7, 3], "line", 2.0, here)
    assert pts == {3: (1.0, 3.0, -1.5), 7: (1.0, 1.0, -1.5)}  # each the nearer point


def test_conflicts_name_the_closest_pairs() -> None:
    found = conflicts({1: [(0, 0, 0)], 2: [(0.6, 0, 0)], 3: [(5, 0, 0), (0, 0.9, 0)]}, 1.0)
    assert found == [(1, 2, 0.6), (1, 3, 0.9)]
    assert conflict_text(found, 1.0) == (
        "vehicles 1 and 2 (0.60 m), 1 and 3 (0.90 m) would be closer than the keep-out 1 m"
    )
    assert conflicts({1: [(0, 0, 0)], 2: [(1.0, 0, 0)]}, 1.0) == []
    assert conflicts({1: [], 2: [(0, 0, 0)]}, 1.0) == []


def test_mission_points_in_local_and_global_frames() -> None:
    origin = GeodeticOrigin(47.0, 8.0, 400.0)
    lat, lon, _ = origin.to_geodetic((3.0, -2.0, 0.0))
    items = [
        MissionItem(
            mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_FRAME_LOCAL_NED, (0, 0, 0, 0, 0, 0, -1)
        ),
        MissionItem(16, mavlink.MAV_FRAME_LOCAL_NED, (0, 0, 0, 0, 1.0, 2.0, -1.5)),
        MissionItem(16, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0, lat, lon, 2.0)),
        MissionItem(16, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0, 0.0, 0.0, 2.0)),  # here
        MissionItem(
            mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_FRAME_GLOBAL, (0, 0, 0, 0, lat, lon, 400)
        ),
    ]
    pts = mission_points(items, origin)
    assert pts[0] == (1.0, 2.0, -1.5)
    assert pts[1] == pytest.approx((3.0, -2.0, -2.0), abs=1e-6)
    assert pts[2] == pytest.approx((3.0, -2.0, 0.0), abs=1e-6)
    assert len(pts) == 3
    assert mission_points(items, None) == [(1.0, 2.0, -1.5)]  # global items need the origin


def test_slots_go_to_the_nearest_vehicles_so_a_group_does_not_cross_itself() -> None:
    from gcs.spread import assign_slots, formation_offsets

    slots = [(0.0, -2.0, 0.0), (0.0, 0.0, 0.0), (0.0, 2.0, 0.0)]
    # Vehicles standing east to west in id order take the slots east to west.
    here = {1: (0.0, 2.1, 0.0), 2: (0.0, 0.2, 0.0), 3: (0.0, -1.8, 0.0)}
    assert assign_slots(here, slots) == {1: slots[2], 2: slots[1], 3: slots[0]}
    # Without a position: the slots left over, by id.
    assert assign_slots({1: None, 2: (0.0, -2.0, 0.0), 3: None}, slots) == {
        1: slots[1],
        2: slots[0],
        3: slots[2],
    }
    with pytest.raises(ValueError, match="2 slots for 3 vehicles"):
        assign_slots(here, slots[:2])
    # A line seen from its centroid: the nearest line slots, wherever the line stands.
    far = {i: (10.0 + p[0], 5.0 + p[1], -1.5) for i, p in here.items()}
    offsets = formation_offsets(far, "line", 2.0)
    assert offsets == {1: (0.0, 2.0, 0.0), 2: (0.0, 0.0, 0.0), 3: (0.0, -2.0, 0.0)}
