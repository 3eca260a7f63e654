"""Offboard setpoints (type_mask, frames), mocap input, the neighbour list, manual control and
GCS heartbeats, as the endpoint hands them to the commander and the estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dialect
from autopilot.guidance.neighbors import NeighborTable
from dialect import mavlink
from tests.contract.harness import ORIGIN, REST_POS_NED_M, Gcs, RestingWorld, make_vehicle

pytestmark = pytest.mark.contract

POS_ONLY = 0b1001_1111_1000  # position + yaw (MAVSDK set_position_ned)
VEL_ONLY = 0b0101_1100_0111  # velocity + yaw rate (MAVSDK set_velocity_body)


def record_setpoints(vehicle):
    seen = []
    original = vehicle.commander.offboard_setpoint

    def record(t_us, sp):
        seen.append(sp)
        return original(t_us, sp)

    vehicle.commander.offboard_setpoint = record
    return seen


def local(gcs, frame, mask, pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0):
    return gcs.mav.set_position_target_local_ned_encode(
        0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, yaw_rate
    )


def test_local_ned_position_and_yaw(vehicle, gcs) -> None:
    seen = record_setpoints(vehicle)
    gcs.send(local(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, pos=(1.0, 2.0, -1.5), yaw=0.5))
    sp = seen[-1]
    assert np.allclose(sp.pos_ned_m, [1.0, 2.0, -1.5]) and sp.yaw_rad == pytest.approx(0.5)
    assert sp.vel_ned_mps is None and sp.accel_ned_mps2 is None and sp.yaw_rate_radps is None


def test_body_ned_velocity_is_rotated_by_heading() -> None:
    yaw = math.pi / 2  # resting nose east
    vehicle = make_vehicle()
    world = RestingWorld(vehicle, yaw_rad=yaw)
    world.run_s(2.5)
    gcs = Gcs(vehicle)
    seen = record_setpoints(vehicle)
    assert vehicle.estimator.nav_state().yaw_rad == pytest.approx(yaw, abs=0.05)
    gcs.send(local(gcs, mavlink.MAV_FRAME_BODY_NED, VEL_ONLY, vel=(1.0, 0.0, -0.2), yaw_rate=0.3))
    sp = seen[-1]
    # Forward at heading east is east in NED.
    assert np.allclose(sp.vel_ned_mps, [0.0, 1.0, -0.2], atol=0.05)
    assert sp.pos_ned_m is None and sp.yaw_rate_radps == pytest.approx(0.3)
    # BODY_OFFSET_NED: position relative to the vehicle in heading axes, yaw relative.
    gcs.send(local(gcs, mavlink.MAV_FRAME_BODY_OFFSET_NED, POS_ONLY, pos=(1.0, 0.0, 0.0), yaw=0.2))
    here = vehicle.estimator.nav_state().pos_ned_m
    assert np.allclose(seen[-1].pos_ned_m, here + np.array([0.0, 1.0, 0.0]), atol=0.05)
    assert seen[-1].yaw_rad == pytest.approx(yaw + 0.2, abs=0.05)
    gcs.send(local(gcs, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, POS_ONLY, pos=(0.0, -1.0, -1.0)))
    assert np.allclose(seen[-1].pos_ned_m, here + np.array([0.0, -1.0, -1.0]), atol=0.01)


def test_refused_setpoints_never_reach_the_commander(vehicle, gcs) -> None:
    seen = record_setpoints(vehicle)
    bad = [
        local(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, pos=(math.nan, 0, -1)),
        local(gcs, mavlink.MAV_FRAME_LOCAL_NED, 0b1001_1111_1100),  # x,y given, z ignored
        local(gcs, mavlink.MAV_FRAME_LOCAL_NED, 0b0000_1101_1111_1111),  # nothing given
        local(gcs, mavlink.MAV_FRAME_LOCAL_NED, VEL_ONLY, vel=(300.0, 0, 0)),
        local(gcs, mavlink.MAV_FRAME_LOCAL_NED, 0b1010_0011_1111, acc=(0, 0, 1)),  # forces
        local(gcs, mavlink.MAV_FRAME_GLOBAL_INT, POS_ONLY),
        local(gcs, mavlink.MAV_FRAME_LOCAL_NED, VEL_ONLY, yaw_rate=math.inf),
    ]
    for msg in bad:
        gcs.send(msg)
    assert seen == []
    # One STATUSTEXT each (a long one comes in 50-character chunks).
    assert len([m for m in gcs.take("STATUSTEXT") if m.chunk_seq == 0]) == len(bad)
    # Addressed to another vehicle: silently not ours.
    gcs.send(
        gcs.mav.set_position_target_local_ned_encode(
            0, 7, 1, 1, POS_ONLY, 1, 1, -1, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    assert seen == [] and gcs.take("STATUSTEXT") == []


def test_global_int_setpoint_through_the_origin(vehicle, gcs) -> None:
    seen = record_setpoints(vehicle)
    target = np.array([2.0, -1.0, -2.0])
    lat, lon, alt = ORIGIN.to_geodetic(target)
    mask = POS_ONLY
    gcs.send(
        gcs.mav.set_position_target_global_int_encode(
            0,
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mask,
            round(lat * 1e7),
            round(lon * 1e7),
            alt - ORIGIN.alt_m,
            0,
            0,
            0,
            0,
            0,
            0,
            1.0,
            0,
        )
    )
    assert np.allclose(seen[-1].pos_ned_m, target, atol=0.02)
    gcs.send(
        gcs.mav.set_position_target_global_int_encode(
            0, 1, 1, mavlink.MAV_FRAME_GLOBAL_INT, VEL_ONLY, 0, 0, 0, 0.5, 0.0, 0.0, 0, 0, 0, 0, 0.1
        )
    )
    assert np.allclose(seen[-1].vel_ned_mps, [0.5, 0, 0]) and seen[-1].pos_ned_m is None


def test_offboard_stream_lets_offboard_engage(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
    for _ in range(10):  # MAVSDK streams at 20 Hz before switching
        gcs.send(local(gcs, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, pos=tuple(REST_POS_NED_M)))
        world.run_s(0.05)
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, 1, 6)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == 0
    world.run_s(0.25)
    assert gcs.take("HEARTBEAT")[-1].custom_mode == 6 << 16
    targets = gcs.take("POSITION_TARGET_LOCAL_NED")
    assert targets and targets[-1].coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED


def test_mocap_messages_feed_the_estimator(world, gcs) -> None:
    vehicle = world.vehicle
    assert np.allclose(vehicle.estimator.nav_state().pos_ned_m, REST_POS_NED_M, atol=0.01)
    # The relay stops; a MAVSDK-style ODOMETRY source and VISION_POSITION_ESTIMATE take over,
    # 4 cm north of the old fix: the estimate follows.
    world.mocap = False
    moved = REST_POS_NED_M + np.array([0.04, 0.0, 0.0])
    mav = dialect.codec(245, 197)
    for i in range(200):
        if i % 2:
            m = mav.odometry_encode(
                world.t_us + 2500,
                14,
                mavlink.MAV_FRAME_BODY_FRD,
                *moved,
                [1, 0, 0, 0],
                0,
                0,
                0,
                0,
                0,
                0,
                [math.nan] * 21,
                [math.nan] * 21,
            )
        else:
            m = mav.vision_position_estimate_encode(world.t_us + 2500, *moved, 0.0, 0.0, 0.0)
        vehicle.receive_mavlink(m.pack(mav), ("127.0.0.1", 14700))
        world.run_s(0.0025 * 4)
    assert np.allclose(vehicle.estimator.nav_state().pos_ned_m, moved, atol=0.01)
    # Garbage poses are dropped and counted, not fused.
    before = vehicle.endpoint.rejected_poses
    bad = mav.att_pos_mocap_encode(world.t_us, [0, 0, 0, 0], 1, 1, 1)
    vehicle.receive_mavlink(bad.pack(mav), ("127.0.0.1", 14700))
    bad = mav.odometry_encode(
        world.t_us,
        mavlink.MAV_FRAME_LOCAL_FLU,
        12,
        1,
        1,
        1,
        [1, 0, 0, 0],
        0,
        0,
        0,
        0,
        0,
        0,
        [0] * 21,
        [0] * 21,
    )
    vehicle.receive_mavlink(bad.pack(mav), ("127.0.0.1", 14700))
    # Another vehicle's own ODOMETRY, routed to us, is its estimate, not a measurement.
    other = dialect.codec(2, 1)
    theirs = other.odometry_encode(
        world.t_us,
        mavlink.MAV_FRAME_LOCAL_NED,
        12,
        3,
        3,
        -1,
        [1, 0, 0, 0],
        0,
        0,
        0,
        0,
        0,
        0,
        [0] * 21,
        [0] * 21,
        0,
        mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT,
    )
    vehicle.receive_mavlink(theirs.pack(other), ("127.0.0.1", 14550))
    assert vehicle.endpoint.rejected_poses == before + 3


def neighbor_msg(mav, t_us, seq, entries, part=(0, 1)):
    def arr(k, fill, typ=float):
        vals = [typ(e[k]) for e in entries]
        return vals + [fill] * (8 - len(vals))

    return mav.us_neighbor_list_encode(
        t_us,
        seq,
        part[0],
        part[1],
        len(entries),
        arr("sysid", 0, int),
        arr("x", 0.0),
        arr("y", 0.0),
        arr("z", 0.0),
        arr("vx", 0.0),
        arr("vy", 0.0),
        arr("vz", 0.0),
        arr("yaw", 0, int),
        arr("age", 0, int),
        arr("flags", 0, int),
    )


def entry(sysid, x=1.0, age=10, flags=7):
    return {
        "sysid": sysid,
        "x": x,
        "y": 2.0,
        "z": -1.0,
        "vx": 0.1,
        "vy": 0.0,
        "vz": 0.0,
        "yaw": 9000,
        "age": age,
        "flags": flags,
    }


def test_neighbor_list_parsed_into_a_table_with_ages(world, gcs) -> None:
    vehicle = world.vehicle
    relay = dialect.codec(251, 1)
    t = world.t_us
    entries = [entry(s) for s in range(2, 10)] + [entry(10, age=400)]
    vehicle.receive_mavlink(neighbor_msg(relay, t, 5, entries[:8], (0, 2)).pack(relay), "relay")
    vehicle.receive_mavlink(neighbor_msg(relay, t, 5, entries[8:], (1, 2)).pack(relay), "relay")
    table: NeighborTable = vehicle.neighbors
    assert len(table) == 9
    fresh = table.fresh(t, 0.2)
    assert [n.sysid for n in fresh] == list(range(2, 10))  # 10 is 400 ms old
    n2 = fresh[0]
    assert n2.age_s(t) == pytest.approx(0.010)
    assert n2.yaw_rad == pytest.approx(math.pi / 2) and np.allclose(n2.vel_ned_mps, [0.1, 0, 0])
    assert table.stale_count(t, 0.2) == 1
    # Frames 6 and 7 lost: counted from the seq gap. Our own id and invalid entries are skipped.
    vehicle.receive_mavlink(
        neighbor_msg(
            relay,
            t + 30_000,
            8,
            [entry(1), entry(3, flags=0), entry(4, x=math.nan), entry(5, x=7.0)],
        ).pack(relay),
        "relay",
    )
    assert table.lost_frames == 2 and table.rejected_entries == 3
    assert table.fresh(t + 30_000, 0.2)[3].pos_ned_m[0] == pytest.approx(7.0)
    # No velocity flag: the velocity is unknown, not zero.
    vehicle.receive_mavlink(
        neighbor_msg(relay, t + 40_000, 9, [entry(6, flags=1)]).pack(relay), "relay"
    )
    assert np.all(
        np.isnan(next(n for n in table.fresh(t + 40_000, 1.0) if n.sysid == 6).vel_ned_mps)
    )


def test_manual_control_and_gcs_heartbeats(vehicle, gcs) -> None:
    got = []
    vehicle.commander.manual_input = got.append
    beats = []
    vehicle.commander.gcs_heartbeat = beats.append
    gcs.send(gcs.mav.manual_control_encode(1, 500, -1000, 250, 32767, 0))
    assert got[-1].pitch == 0.5 and got[-1].roll == -1.0 and got[-1].throttle == 0.25
    assert got[-1].yaw == 0.0  # INT16_MAX: axis not given
    gcs.send(gcs.mav.manual_control_encode(4, 500, 0, 0, 0, 0))  # another vehicle's
    assert len(got) == 1
    gcs.send(gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    relay = dialect.codec(251, 1)
    vehicle.receive_mavlink(
        relay.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 0).pack(relay), "relay"
    )
    peer = dialect.codec(2, 1)  # another helicopter is not a GCS
    vehicle.receive_mavlink(
        peer.heartbeat_encode(mavlink.MAV_TYPE_COAXIAL, 0, 0, 0, 0).pack(peer), "heli2"
    )
    assert len(beats) == 1


def test_flock_params_are_answered_not_ignored(vehicle, gcs) -> None:
    gcs.send(gcs.mav.us_flock_params_encode(1, 1, 1, 1, 0.5, 3, 1, 0.5, 1, 0))
    assert any("flock" in t for t in gcs.texts())
    gcs.send(gcs.mav.us_flock_params_encode(1, 1, 1, 1, 0.5, 3, 1, 0.5, 9, 0))  # not ours
    assert gcs.texts() == []


def test_mavproxy_velocity_and_position_masks(vehicle, gcs) -> None:
    """MAVProxy sets FORCE_SET beside all acceleration-ignore bits: it means nothing there."""
    seen = record_setpoints(vehicle)
    gcs.send(local(gcs, mavlink.MAV_FRAME_BODY_NED, 4039, vel=(0.3, 0.0, 0.0)))
    assert seen[-1].vel_ned_mps is not None and seen[-1].pos_ned_m is None
    assert seen[-1].yaw_rad is None and seen[-1].yaw_rate_radps is None
    gcs.send(local(gcs, mavlink.MAV_FRAME_BODY_NED, 3576, pos=(1.0, 0.5, -1.0)))
    assert np.allclose(seen[-1].pos_ned_m, [1.0, 0.5, -1.0])
    assert len(seen) == 2 and gcs.texts() == []
