from __future__ import annotations

import math
from pathlib import Path

import pytest

from sitl.scenario import ScenarioError, load_scenario, parse_scenario, shipped_scenarios

pytestmark = pytest.mark.unit


def test_shipped_scenarios_load() -> None:
    names = shipped_scenarios()
    assert "hover" in names
    for name in names:
        assert load_scenario(name).vehicles


def test_defaults_and_vehicle_count() -> None:
    s = parse_scenario("[world]\nseed = 5\n")
    assert (s.physics_hz, s.frame_hz, s.physics_per_frame, s.seed) == (400.0, 100.0, 4, 5)
    three = s.with_vehicles(3)
    assert [v.sysid for v in three.vehicles] == [1, 2, 3]
    assert [v.start_ned_m for v in three.vehicles] == [(0, 0, 0), (-1.5, 0, 0), (0, -1.5, 0)]
    fifty = s.with_vehicles(50)
    starts = [v.start_ned_m for v in fifty.vehicles]
    assert len(set(starts)) == 50
    assert all(math.hypot(n, e) <= 5.5 for n, e, _ in starts)
    gaps = [math.dist(a, b) for i, a in enumerate(starts) for b in starts[i + 1 :]]
    assert min(gaps) >= 1.0


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[world]\nframe_hz = 300\n", "divide"),
        ("[world]\nphysics_hz = 'fast'\n", "world.physics_hz"),
        ("[link]\nloss = 1.5\n", "link.loss"),
        ("[link]\nneighbor_loss = -0.1\n", "link.neighbor_loss"),
        ("[link]\nneighbor_delay_ms = -5\n", "link.neighbor_delay_ms"),
        ("[[event]]\nkind = 'eclipse'\nstart_s = 1\nend_s = 2\n", "event kind"),
        ("[[vehicle]]\nstart_ned_m = [9.0, 0.0, 0.0]\n", "outside the arena"),
        ("[[vehicle]]\nsysid = 2\n[[vehicle]]\nsysid = 2\n", "twice"),
        ("[[vehicle]]\nstart_ned_m = [0.0, 0.0]\n", "three numbers"),
        ("[wrld]\n", "unknown section"),
        ("[world\n", "scenario.toml"),
    ],
)
def test_bad_scenarios_name_the_field(text: str, words: str) -> None:
    with pytest.raises(ScenarioError, match=words):
        parse_scenario(text, "scenario.toml")


def test_neighbour_link_faults_and_occlusion_events_parse() -> None:
    s = parse_scenario(
        "[link]\nneighbor_loss = 0.3\nneighbor_delay_ms = 200\n"
        "[[event]]\nkind = 'mocap_occlusion'\nsysid = 2\nstart_s = 5\nend_s = 9\n"
    )
    assert (s.link_loss, s.neighbor_loss, s.neighbor_delay_ms) == (0.0, 0.3, 200.0)
    assert s.events[0].kind == "mocap_occlusion" and s.events[0].sysid == 2
    assert parse_scenario("").neighbor_loss is None  # as the link's


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_an_arena_sets_the_flying_volume_everywhere() -> None:
    """[arena]: the world's crash detector, the tracked volume and the vehicle's fence follow it;
    a bad one is refused, naming the field."""
    from sitl.crash import CrashDetector
    from sitl.launcher import vehicle_params

    s = parse_scenario(
        "[arena]\nradius_m = 50.0\nheight_m = 30.0\n[[vehicle]]\nstart_ned_m = [20.0, 0.0, 0.0]\n"
    )
    assert (s.arena_radius_m, s.arena_height_m) == (50.0, 30.0)
    assert dict(vehicle_params(s, s.vehicles[0]))["GF_RADIUS"] == 50.0
    assert "GF_RADIUS" not in dict(vehicle_params(parse_scenario(""), s.vehicles[0]))
    det = CrashDetector(arena_radius_m=50.0, arena_height_m=30.0)
    assert det.arena_radius_m == 50.0 and det.arena_height_m == 30.0
    with pytest.raises(ScenarioError, match="outside the arena"):
        parse_scenario("[[vehicle]]\nstart_ned_m = [20.0, 0.0, 0.0]\n")
    with pytest.raises(ScenarioError, match="arena radius_m"):
        parse_scenario("[arena]\nradius_m = 0.5\n")
    with pytest.raises(ScenarioError, match="arena: unknown"):
        parse_scenario("[arena]\nwidth_m = 5.0\n")
