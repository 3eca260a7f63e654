"""The mission protocol: upload (INT and legacy), download, clear, set current, partial and
failed uploads leaving the previous mission intact, timeouts and retries on the vehicle clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.mavlink.mission_protocol import ITEM_TIMEOUT_US, MAX_ITEMS, MAX_RETRIES
from dialect import mavlink
from tests.contract.harness import ORIGIN

pytestmark = [pytest.mark.contract, pytest.mark.quick_vehicle]

REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
WP = mavlink.MAV_CMD_NAV_WAYPOINT
ARENA_POINTS = [
    np.array([1.0, 1.0, -1.0]),
    np.array([-2.0, 1.5, -1.5]),
    np.array([0.5, -2.0, -2.0]),
]


def item_int(
    gcs, seq, pos_ned_m=None, command=WP, frame=REL, params=(0, 0, 0, math.nan), home_alt_m=None
):
    if pos_ned_m is None:
        x = y = 0
        z = 0.0
    else:
        lat, lon, alt = ORIGIN.to_geodetic(pos_ned_m)
        x, y = round(lat * 1e7), round(lon * 1e7)
        z = (
            alt - (home_alt_m if home_alt_m is not None else ORIGIN.alt_m)
            if frame in (REL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
            else alt
        )
    return gcs.mav.mission_item_int_encode(
        1,
        1,
        seq,
        frame,
        command,
        int(seq == 0),
        1,
        *params,
        x,
        y,
        z,
        mavlink.MAV_MISSION_TYPE_MISSION,
    )


def upload(gcs, items, legacy_items=False):
    """MAVSDK-style upload; returns the final MISSION_ACK type."""
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION))
    for _ in range(len(items) + 1):
        reqs = gcs.take("MISSION_REQUEST_INT")
        acks = gcs.take("MISSION_ACK")
        if acks:
            assert not reqs
            return acks[-1].type
        assert len(reqs) == 1
        gcs.send(items[reqs[0].seq])
    raise AssertionError("upload did not finish")


def download(gcs, as_int=True):
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    (count,) = gcs.take("MISSION_COUNT")
    assert (count.target_system, count.target_component) == (245, 190)
    out = []
    for seq in range(count.count):
        if as_int:
            gcs.send(gcs.mav.mission_request_int_encode(1, 1, seq))
            (it,) = gcs.take("MISSION_ITEM_INT")
        else:
            gcs.send(gcs.mav.mission_request_encode(1, 1, seq))
            (it,) = gcs.take("MISSION_ITEM")
        assert it.seq == seq
        out.append(it)
    gcs.send(gcs.mav.mission_ack_encode(1, 1, 0))
    return out


def commander_items(vehicle):
    return vehicle.commander._mission_items


def test_upload_download_round_trip(vehicle, gcs) -> None:
    items = [item_int(gcs, i, p) for i, p in enumerate(ARENA_POINTS)]
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    got = commander_items(vehicle)
    assert [it.seq for it in got] == [0, 1, 2]
    for it, p in zip(got, ARENA_POINTS, strict=True):
        # Home is at the arena origin until arming: relative altitudes are above it.
        assert np.allclose(it.pos_ned_m, p, atol=0.02)
    back = download(gcs)
    for a, b in zip(back, items, strict=True):
        assert (a.x, a.y, a.command, a.frame) == (b.x, b.y, b.command, b.frame)
        assert a.z == pytest.approx(b.z)
    legacy = download(gcs, as_int=False)
    assert legacy[1].x == pytest.approx(items[1].x / 1e7, abs=1e-6)
    world_mc = vehicle.commander.status()
    assert world_mc.mission_count == 3


def test_legacy_items_and_local_frames(vehicle, gcs) -> None:
    items = [
        gcs.mav.mission_item_encode(
            1, 1, 0, mavlink.MAV_FRAME_LOCAL_NED, WP, 1, 1, 0, 0, 0, math.nan, 1.0, 2.0, -1.0
        ),
        gcs.mav.mission_item_encode(
            1,
            1,
            1,
            mavlink.MAV_FRAME_MISSION,
            mavlink.MAV_CMD_DO_CHANGE_SPEED,
            0,
            1,
            1,
            0.5,
            -1,
            0,
            0,
            0,
            0,
        ),
        gcs.mav.mission_item_encode(
            1,
            1,
            2,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_CMD_NAV_LAND,
            0,
            1,
            0,
            0,
            0,
            math.nan,
            0,
            0,
            0,
        ),
    ]
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    got = commander_items(vehicle)
    assert np.allclose(got[0].pos_ned_m, [1.0, 2.0, -1.0])
    assert got[1].pos_ned_m is None and got[1].params[1] == 0.5
    assert got[2].pos_ned_m is None  # land here
    back = download(gcs)
    assert back[0].frame == mavlink.MAV_FRAME_LOCAL_NED and back[0].x == 10000


def test_takeoff_item_without_position_keeps_its_altitude(vehicle, gcs) -> None:
    items = [item_int(gcs, 0, None, mavlink.MAV_CMD_NAV_TAKEOFF), item_int(gcs, 1, ARENA_POINTS[0])]
    items[0] = gcs.mav.mission_item_int_encode(
        1, 1, 0, REL, mavlink.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0, 0, math.nan, 0, 0, 1.2
    )
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    takeoff = commander_items(vehicle)[0]
    assert takeoff.pos_ned_m[2] == pytest.approx(-1.2, abs=1e-3)


def test_home_item_at_seq0_is_accepted_and_seqs_translate(world, gcs) -> None:
    vehicle = world.vehicle
    home = gcs.mav.mission_item_int_encode(
        1,
        1,
        0,
        mavlink.MAV_FRAME_GLOBAL,
        WP,
        1,
        1,
        0,
        0,
        0,
        0,
        round(ORIGIN.lat_deg * 1e7),
        round(ORIGIN.lon_deg * 1e7),
        ORIGIN.alt_m,
    )
    items = [home] + [item_int(gcs, i + 1, p) for i, p in enumerate(ARENA_POINTS)]
    items.append(
        gcs.mav.mission_item_int_encode(
            1, 1, 4, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_JUMP, 0, 1, 1, 2, 0, 0, 0, 0, 0
        )
    )
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    got = commander_items(vehicle)
    assert len(got) == 4 and [it.seq for it in got] == [0, 1, 2, 3]
    assert got[3].params[0] == 0  # DO_JUMP to MAVLink seq 1 = the commander's item 0
    assert len(download(gcs)) == 5  # downloads as uploaded, home included
    world.run_s(1.1)
    mc = gcs.take("MISSION_CURRENT")[-1]
    assert mc.seq == 1 and mc.total == 5
    gcs.send(gcs.mav.mission_set_current_encode(1, 1, 2))
    world.run_s(0.01)
    assert vehicle.commander.status().mission_current == 1
    assert gcs.take("MISSION_CURRENT")[0].seq == 2


def test_clear_all(vehicle, gcs) -> None:
    upload(gcs, [item_int(gcs, 0, ARENA_POINTS[0])])
    gcs.send(gcs.mav.mission_clear_all_encode(1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    assert gcs.take("MISSION_ACK")[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert commander_items(vehicle) == [] and download(gcs) == []


def test_bad_item_fails_and_keeps_previous_mission(vehicle, gcs) -> None:
    upload(gcs, [item_int(gcs, i, p) for i, p in enumerate(ARENA_POINTS)])
    before = list(commander_items(vehicle))
    bad_sets = [
        (
            [
                item_int(gcs, 0, ARENA_POINTS[0]),
                item_int(gcs, 1, ARENA_POINTS[1], command=mavlink.MAV_CMD_DO_SET_SERVO),
            ],
            mavlink.MAV_MISSION_UNSUPPORTED,
        ),
        (
            [item_int(gcs, 0, ARENA_POINTS[0], frame=mavlink.MAV_FRAME_BODY_FRD)],
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        ),
        (
            [item_int(gcs, 0, ARENA_POINTS[0], params=(math.inf, 0, 0, 0))],
            mavlink.MAV_MISSION_INVALID_PARAM1,
        ),
        ([item_int(gcs, 0, np.array([5000.0, 0.0, -1.0]))], mavlink.MAV_MISSION_INVALID_PARAM5_X),
    ]
    for items, result in bad_sets:
        assert upload(gcs, items) == result
        assert commander_items(vehicle) == before
        assert gcs.take("STATUSTEXT")
    assert len(download(gcs)) == 3


def test_oversized_mission_is_refused(vehicle, gcs) -> None:
    gcs.send(gcs.mav.mission_count_encode(1, 1, MAX_ITEMS + 1, 0))
    assert gcs.take("MISSION_ACK")[0].type == mavlink.MAV_MISSION_NO_SPACE
    assert gcs.take("MISSION_REQUEST_INT") == []


def test_lost_item_is_rerequested_then_upload_cancelled_on_vehicle_time(world, gcs) -> None:
    vehicle = world.vehicle
    upload(gcs, [item_int(gcs, 0, ARENA_POINTS[0])])
    before = list(commander_items(vehicle))
    gcs.send(gcs.mav.mission_count_encode(1, 1, 3, 0))
    assert gcs.take("MISSION_REQUEST_INT")[0].seq == 0
    gcs.send(item_int(gcs, 0, ARENA_POINTS[1]))
    assert gcs.take("MISSION_REQUEST_INT")[0].seq == 1
    # Item 1 never comes: just before the timeout, nothing; after it, item 1 again.
    world.run_s(ITEM_TIMEOUT_US * 1e-6 - 0.05)
    assert gcs.take("MISSION_REQUEST_INT") == []
    world.run_s(0.1)
    assert [r.seq for r in gcs.take("MISSION_REQUEST_INT")] == [1]
    world.run_s(ITEM_TIMEOUT_US * 1e-6 * (MAX_RETRIES + 1))
    assert len(gcs.take("MISSION_REQUEST_INT")) == MAX_RETRIES - 1
    assert gcs.take("MISSION_ACK")[0].type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert commander_items(vehicle) == before
    # A GCS that missed the cancel resends the last item it sent, and hears it again.
    gcs.send(item_int(gcs, 0, ARENA_POINTS[1]))
    assert [a.type for a in gcs.take("MISSION_ACK")] == [mavlink.MAV_MISSION_OPERATION_CANCELLED]
    assert gcs.take("MISSION_REQUEST_INT") == []
    assert commander_items(vehicle) == before


def test_out_of_order_item_asks_for_the_expected_one(vehicle, gcs) -> None:
    gcs.send(gcs.mav.mission_count_encode(1, 1, 2, 0))
    gcs.take("MISSION_REQUEST_INT")
    gcs.send(item_int(gcs, 1, ARENA_POINTS[1]))
    assert [r.seq for r in gcs.take("MISSION_REQUEST_INT")] == [0]
    gcs.send(item_int(gcs, 0, ARENA_POINTS[0]))
    assert [r.seq for r in gcs.take("MISSION_REQUEST_INT")] == [1]
    # The GCS never heard that request, so it resends item 0: kept once, and item 1 asked again.
    gcs.send(item_int(gcs, 0, ARENA_POINTS[0]))
    assert [r.seq for r in gcs.take("MISSION_REQUEST_INT")] == [1]
    gcs.send(item_int(gcs, 1, ARENA_POINTS[1]))
    assert gcs.take("MISSION_ACK")[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert len(commander_items(vehicle)) == 2


def test_gcs_cancel_and_second_uploader(vehicle, gcs) -> None:
    from tests.contract.harness import Gcs

    other = Gcs(vehicle, sysid=255, compid=230, peer=("127.0.0.1", 14550))
    gcs.send(gcs.mav.mission_count_encode(1, 1, 2, 0))
    other.send(other.mav.mission_count_encode(1, 1, 1, 0))
    assert other.take("MISSION_ACK")[0].type == mavlink.MAV_MISSION_DENIED
    gcs.send(gcs.mav.mission_ack_encode(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0))
    assert not vehicle.endpoint.mission.uploading


@pytest.mark.parametrize(
    "mission_type", [mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY]
)
def test_fence_and_rally_unsupported(vehicle, gcs, mission_type) -> None:
    gcs.send(gcs.mav.mission_count_encode(1, 1, 1, mission_type))
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, mission_type))
    acks = gcs.take("MISSION_ACK")
    assert [a.type for a in acks] == [mavlink.MAV_MISSION_UNSUPPORTED] * 2
    assert {a.mission_type for a in acks} == {mission_type}


def test_empty_upload_clears(vehicle, gcs) -> None:
    upload(gcs, [item_int(gcs, 0, ARENA_POINTS[0])])
    gcs.send(gcs.mav.mission_count_encode(1, 1, 0, 0))
    assert gcs.take("MISSION_ACK")[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert commander_items(vehicle) == []


def test_mission_current_follows_an_upload_at_once(world, gcs) -> None:
    world.run_s(0.01)
    gcs.take()
    upload(gcs, [item_int(gcs, i, p) for i, p in enumerate(ARENA_POINTS)])
    world.run_s(0.01)  # one step, far less than the 1 Hz period
    (mc,) = gcs.take("MISSION_CURRENT")
    assert mc.total == 3 and mc.seq == 0
    assert mc.mission_state == mavlink.MISSION_STATE_NOT_STARTED


def test_a_lost_final_ack_is_answered_again_when_the_last_item_comes_again(world, gcs) -> None:
    items = [item_int(gcs, i, p) for i, p in enumerate(ARENA_POINTS)]
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    # The GCS never heard that ACK (a lossy link): it resends the last item, as it must.
    gcs.send(items[-1])
    acks = gcs.take("MISSION_ACK")
    assert [a.type for a in acks] == [mavlink.MAV_MISSION_ACCEPTED]
    assert world.vehicle.commander.status().mission_count == len(items)
    # Only the last item of the finished upload, and only for its sender.
    gcs.send(items[0])
    assert gcs.take("MISSION_ACK") == []
