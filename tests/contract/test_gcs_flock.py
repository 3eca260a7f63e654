"""The GCS side of the flock and of separation against scripted vehicles over loopback UDP:
conflicting multi-vehicle targets refused (naming the vehicles) and their override, a group's
goto spread in a pattern, per-vehicle missions checked against each other, flock offsets (each
vehicle its own), flock parameters read and written, flock start with a goal."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

import pytest

from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from gcs.files import MissionItem
from gcs.fleet import Fleet
from gcs.scripted_peer import ScriptedPeer

pytestmark = pytest.mark.contract

ORIGIN = GeodeticOrigin(47.3977420, 8.5455940, 488.0)  # the scripted peer's


@pytest.fixture
def fleet() -> Iterator[Fleet]:
    f = Fleet(["udpin:127.0.0.1:0"], timeout_s=0.3, retries=2).start()
    yield f
    f.close()


@pytest.fixture
def peers(fleet: Fleet) -> Iterator[list[ScriptedPeer]]:
    addr = ("127.0.0.1", fleet.links[0].local_port)
    ps = [ScriptedPeer(i, addr).start() for i in (1, 2, 3)]
    assert fleet.wait_for_vehicles(3, timeout_s=5.0) == [1, 2, 3]
    fleet.wait_until("all", lambda st: st.origin is not None, 3.0)
    yield ps
    for p in ps:
        p.stop()


def _repositions(peer: ScriptedPeer) -> list[tuple[float, float, float]]:
    out = []
    for _, m in peer.messages("COMMAND_INT"):
        if m.command == mavlink.MAV_CMD_DO_REPOSITION:
            n, e, d = (float(v) for v in ORIGIN.to_ned(m.x / 1e7, m.y / 1e7, m.z))
            out.append((n, e, d))
    return out


def test_one_point_for_a_group_is_refused_naming_the_vehicles(
    fleet: Fleet, peers: list[ScriptedPeer]
) -> None:
    results = fleet.goto("all", (2.0, 1.0, -1.5))
    assert [r.status for r in results.values()] == ["REFUSED"] * 3
    assert "vehicles 1 and 2 (0.00 m), 1 and 3 (0.00 m), 2 and 3 (0.00 m)" in results[1].detail
    assert "keep-out 1 m" in results[1].detail
    assert all(_repositions(p) == [] for p in peers)  # nothing was sent
    forced = fleet.goto([1, 2], (2.0, 1.0, -1.5), force=True)
    assert all(r.ok for r in forced.values())
    for p in peers[:2]:
        assert _repositions(p)[-1] == pytest.approx((2.0, 1.0, -1.5), abs=0.02)
    assert fleet.goto(3, (2.0, 1.0, -1.5))[3].ok  # one vehicle: nothing to conflict with


def test_a_group_goto_spreads_in_a_pattern_about_the_point(
    fleet: Fleet, peers: list[ScriptedPeer]
) -> None:
    results = fleet.goto("all", (1.0, -1.0, -2.0), spread="circle", spacing_m=1.5)
    assert all(r.ok for r in results.values())
    points = [_repositions(p)[-1] for p in peers]
    for a, b in itertools.combinations(points, 2):
        assert math.dist(a, b) == pytest.approx(1.5, abs=0.03)  # a triangle of 1.5 m sides
    centre = [sum(c) / 3 for c in zip(*points, strict=True)]
    assert centre == pytest.approx([1.0, -1.0, -2.0], abs=0.02)
    tight = fleet.goto("all", (1.0, -1.0, -2.0), spread="line", spacing_m=0.5)
    assert all(r.status == "REFUSED" for r in tight.values())  # 0.5 m apart: too close


def test_per_vehicle_missions_are_checked_against_each_other(
    fleet: Fleet, peers: list[ScriptedPeer]
) -> None:
    def wp(n: float, e: float) -> MissionItem:
        return MissionItem(16, mavlink.MAV_FRAME_LOCAL_NED, (0, 0, 0, math.nan, n, e, -1.5))

    crossing = {1: [wp(-2, 0), wp(2, 0)], 2: [wp(0, -2), wp(0, 2)]}
    assert all(r.ok for r in fleet.mission_upload_each(crossing).values())
    shared = {1: [wp(-2, 0), wp(0, 0.4)], 3: [wp(0, 0), wp(2, 2)]}
    refused = fleet.mission_upload_each(shared)
    assert [r.status for r in refused.values()] == ["REFUSED", "REFUSED"]
    assert "vehicles 1 and 3 (0.40 m)" in refused[1].detail
    assert peers[2].mission == []
    assert all(r.ok for r in fleet.mission_upload_each(shared, force=True).values())


def test_flock_offsets_each_vehicle_its_own(fleet: Fleet, peers: list[ScriptedPeer]) -> None:
    offsets = {1: (1.0, 0.0, 0.0), 2: (-0.5, 0.8, 0.0), 3: (-0.5, -0.8, -0.2)}
    results = fleet.flock_offset(
        offsets, reference="leader", leader_sysid=1, yaw_policy="fixed", yaw_deg=90.0
    )
    assert all(r.ok for r in results.values())
    for p in peers:
        (cmd,) = [
            m for _, m in p.messages("COMMAND_LONG") if m.command == mavlink.MAV_CMD_US_FLOCK_OFFSET
        ]
        assert (cmd.param1, cmd.param2, cmd.param3, cmd.param4) == (1, 1, 2, 90)
        assert (cmd.param5, cmd.param6, cmd.param7) == pytest.approx(offsets[p.sysid])
    with pytest.raises(ValueError, match="reference"):
        fleet.flock_offset({1: (0, 0, 0)}, reference="middle")
    with pytest.raises(ValueError, match="three numbers"):
        fleet.flock_offset({1: (0, math.nan, 0)})


def test_flock_params_read_write_and_refusal(fleet: Fleet, peers: list[ScriptedPeer]) -> None:
    got = fleet.flock_params_get("all")
    assert all(r.ok for r in got.values())
    assert got[2].value["separation_radius"] == pytest.approx(1.8)
    changed = fleet.flock_params_set([1, 2], {"separation_radius": 2.2, "max_speed": 0.5})
    assert all(r.ok for r in changed.values())
    assert peers[0].script.flock_params[4] == pytest.approx(2.2)
    assert peers[2].script.flock_params[4] == pytest.approx(1.8)  # not targeted
    refused = fleet.flock_params_set(3, {"cohesion_weight": -1.0})[3]
    assert refused.status == "REFUSED" and "cohesion_weight 0.3" in refused.detail
    with pytest.raises(ValueError, match="unknown flock parameter"):
        fleet.flock_params_set(1, {"gravity": 1.0})


def test_flock_start_with_a_goal_and_goal_only_in_flock(
    fleet: Fleet, peers: list[ScriptedPeer]
) -> None:
    refused = fleet.flock_goal("all", (3.0, 0.0, -2.0))
    assert all(r.status == "REFUSED" and "not in FLOCK" in r.detail for r in refused.values())
    started = fleet.flock_start([1, 2], (3.0, 0.0, -2.0))
    assert all(r.ok for r in started.values())
    for p in peers[:2]:
        assert p.custom_mode == 12 << 16  # FLOCK
        assert _repositions(p)[-1] == pytest.approx((3.0, 0.0, -2.0), abs=0.02)
    assert _repositions(peers[2]) == []
    assert all(r.ok for r in fleet.flock_stop([1, 2]).values())
