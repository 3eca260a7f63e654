"""Bad input changes nothing and crashes nothing; MAVLink 2 signing per link."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dialect
from dialect import mavlink

pytestmark = pytest.mark.contract


def snapshot(vehicle):
    st = vehicle.commander.status()
    return (
        st.mode,
        st.armed,
        st.mission_count,
        tuple(st.home_ned_m),
        vehicle.params.revision,
        vehicle.endpoint.origin,
    )


def test_garbage_truncated_and_corrupt_packets(world, gcs) -> None:
    vehicle = world.vehicle
    before = snapshot(vehicle)
    rng = np.random.default_rng(3)
    arm = gcs.mav.command_long_encode(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0
    ).pack(gcs.mav)
    corrupt = bytearray(arm)
    corrupt[14] ^= 0xFF  # a payload byte: the CRC no longer matches
    blobs = [
        b"",
        b"\xfd",
        bytes(rng.integers(0, 256, 5000, dtype=np.uint8)),
        arm[:-3],
        bytes(corrupt),
        b"\xfd\xff" + bytes(300),
        b"\xfe\x09" + bytes(20),
    ]
    for blob in blobs:
        gcs.send_raw(blob)
        world.run_s(0.01)
    assert snapshot(vehicle) == before
    assert not [m for m in gcs.take("COMMAND_ACK")]
    assert vehicle.endpoint.link(gcs.peer).rejected > 0
    # The link still works afterwards.
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == 0


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e30, -1e30])
def test_non_finite_and_absurd_command_params(world, gcs, value) -> None:
    vehicle = world.vehicle
    before = snapshot(vehicle)
    for command in (
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
        mavlink.MAV_CMD_DO_SET_MODE,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_DO_SET_HOME,
        mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_MISSION_START,
        mavlink.MAV_CMD_DO_CHANGE_SPEED,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        mavlink.MAV_CMD_US_FLOCK_OFFSET,
    ):
        if command == mavlink.MAV_CMD_DO_SET_HOME and math.isnan(value):
            continue  # NaN location is MAVLink's "here": a valid DO_SET_HOME
        gcs.command_long(command, *([value] * 7))
        ack = gcs.ack(command)
        # MISSION_START with an unusable first item starts from the beginning (PX4 does too);
        # with no mission it is refused anyway.
        assert ack.result != mavlink.MAV_RESULT_ACCEPTED, (command, value)
        gcs.send(
            gcs.mav.command_int_encode(
                1, 1, 0, command, 0, 0, *([value] * 4), 2**31 - 1, -(2**31), value
            )
        )
        gcs.ack(command)
    world.run_s(0.05)
    assert snapshot(vehicle)[:5] == before[:5]


def test_out_of_range_origin_and_mission_items(world, gcs) -> None:
    vehicle = world.vehicle
    before = snapshot(vehicle)
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 950000000, 0, 0, 0))  # lat 95 deg
    assert vehicle.endpoint.origin == before[5] and gcs.take("STATUSTEXT")
    gcs.send(gcs.mav.mission_count_encode(1, 1, 1, 0))
    gcs.send(
        gcs.mav.mission_item_int_encode(
            1, 1, 0, 6, 16, 1, 1, 0, 0, 0, 0, 2**31 - 1, 2**31 - 1, math.nan
        )
    )
    assert gcs.take("MISSION_ACK")[0].type != mavlink.MAV_MISSION_ACCEPTED
    assert snapshot(vehicle) == before


def test_origin_not_changed_while_armed(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
    origin = world.vehicle.endpoint.origin
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 470000000, 80000000, 0, 0))
    assert world.vehicle.endpoint.origin == origin
    assert any("armed" in t for t in gcs.texts())


KEY = bytes(range(32))


def signing_gcs_codec():
    mav = dialect.codec(245, 190)
    mav.signing.secret_key = KEY
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 1
    mav.signing.timestamp = 400_000_000_000  # 10 us units since 2015
    return mav


def test_signing_set_over_trusted_link_then_enforced(world, gcs) -> None:
    vehicle = world.vehicle
    setup = gcs.mav.setup_signing_encode(1, 1, list(KEY), 400_000_000_000)
    gcs.send(setup)  # untrusted link: refused
    assert not vehicle.endpoint.link(gcs.peer).signed
    assert any("trusted" in t for t in gcs.texts())
    gcs.send(setup, trusted=True)
    assert vehicle.endpoint.link(gcs.peer).signed
    assert gcs.peer in vehicle.signed_peers()

    # Unsigned commands are now dropped on this link.
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    gcs.rx.signing.secret_key = KEY  # our receiver checks the vehicle's signatures
    assert gcs.take("COMMAND_ACK") == []
    signer = signing_gcs_codec()
    vehicle.receive_mavlink(
        signer.command_long_encode(
            1,
            1,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            0,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            0,
            0,
            0,
            0,
            0,
            0,
        ).pack(signer),
        gcs.peer,
    )
    acks = gcs.take("COMMAND_ACK")
    assert len(acks) == 1 and acks[0].result == 0
    world.run_s(1.1)
    telemetry = gcs.take()
    assert telemetry and all(m.get_signed() for m in telemetry)  # everything to us is signed
    # A wrong key is rejected.
    wrong = signing_gcs_codec()
    wrong.signing.secret_key = bytes(32 * [7])
    wrong.signing.timestamp = 500_000_000_000
    vehicle.receive_mavlink(
        wrong.command_long_encode(
            1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
        ).pack(wrong),
        gcs.peer,
    )
    assert gcs.take("COMMAND_ACK") == []
    # Other links stay unsigned (MAVSDK cannot sign).
    other_peer = ("127.0.0.1", 14550)
    other = dialect.codec(255, 230)
    vehicle.receive_mavlink(
        other.command_long_encode(
            1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
        ).pack(other),
        other_peer,
    )
    outs = [(p, d) for p, d in vehicle.take_outgoing() if p == other_peer]
    assert outs


def test_signing_key_never_changes_while_armed(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
    gcs.send(gcs.mav.setup_signing_encode(1, 1, list(KEY), 400_000_000_000), trusted=True)
    assert not world.vehicle.endpoint.link(gcs.peer).signed
    assert any("armed" in t for t in gcs.texts())


def test_all_zero_key_turns_signing_off(world, gcs) -> None:
    gcs.send(gcs.mav.setup_signing_encode(1, 1, list(KEY), 400_000_000_000), trusted=True)
    signer = signing_gcs_codec()
    off = signer.setup_signing_encode(1, 1, [0] * 32, 0)
    world.vehicle.receive_mavlink(off.pack(signer), gcs.peer)
    assert not world.vehicle.endpoint.link(gcs.peer).signed
