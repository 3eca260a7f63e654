"""Bad input changes nothing and crashes nothing; MAVLink 2 signing per link."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import dialect
from autopilot.vehicle import Vehicle, VehicleConfig
from dialect import mavlink
from tests.contract.harness import ORIGIN, Gcs, contract_core, make_vehicle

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
T0_10US = 400_000_000_000  # signing timestamp, 10 us units since 2015
HOURS_10US = 3600 * 100_000
OTHER_PEER = ("127.0.0.1", 14550)  # a second port of the same host (MAVProxy / QGC's)


def signing_gcs_codec(key: bytes = KEY, timestamp: int = T0_10US, sysid: int = 245):
    mav = dialect.codec(sysid, 190)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 1
    mav.signing.timestamp = timestamp
    return mav


def request_version(codec) -> bytes:
    return codec.command_long_encode(
        1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
    ).pack(codec)


def acks_for(vehicle, peer) -> list:
    rx = dialect.codec(255, 0)
    out = []
    for p, data in vehicle.take_outgoing():
        if p in (peer, None):
            out += [m for m in rx.parse_buffer(data) or [] if m.get_type() == "COMMAND_ACK"]
    return out


def turn_signing_on(world, gcs) -> None:
    gcs.send(gcs.mav.setup_signing_encode(1, 1, list(KEY), T0_10US), trusted=True)
    assert world.vehicle.endpoint.signing.enabled
    gcs.take()


def test_signing_set_over_trusted_link_then_enforced_on_every_link(world, gcs) -> None:
    vehicle = world.vehicle
    setup = gcs.mav.setup_signing_encode(1, 1, list(KEY), T0_10US)
    gcs.send(setup)  # untrusted link: refused
    assert not vehicle.endpoint.signing.enabled
    assert any("trusted" in t for t in gcs.texts())
    gcs.send(setup, trusted=True)
    assert vehicle.endpoint.signing.enabled
    assert any("signing on" in t for t in gcs.texts())

    # Unsigned commands are dropped on this link, and the sender hears why.
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert gcs.take("COMMAND_ACK") == []
    assert any("unsigned COMMAND_LONG refused" in t for t in gcs.texts())
    # ... and from any other address: signing is the system's, not the peer's.
    other = dialect.codec(255, 230)
    vehicle.receive_mavlink(request_version(other), OTHER_PEER)
    vehicle.receive_mavlink(request_version(other), OTHER_PEER, trusted=True)
    assert acks_for(vehicle, OTHER_PEER) == []
    assert vehicle.endpoint.link(OTHER_PEER).rejected == 2

    signer = signing_gcs_codec()
    vehicle.receive_mavlink(request_version(signer), gcs.peer)
    acks = gcs.take("COMMAND_ACK")
    assert len(acks) == 1 and acks[0].result == 0
    # A signed command from the second port is as good as one from the first.
    vehicle.receive_mavlink(request_version(signer), OTHER_PEER)
    assert [a.result for a in acks_for(vehicle, OTHER_PEER)] == [0]

    gcs.take()
    gcs.rx.signing.secret_key = KEY  # our receiver now checks the vehicle's signatures
    world.run_s(1.1)
    telemetry = gcs.take()
    assert telemetry and all(m.get_signed() for m in telemetry)  # everything sent is signed
    # The tracking relay's position feed (unsigned, from the trusted host) is still fused.
    assert vehicle.estimator.nav_state().health.mocap_age_s < 0.05
    # A wrong key is rejected, and said to be a signature problem.
    wrong = signing_gcs_codec(bytes(32 * [7]), 500_000_000_000)
    world.run_s(5.1)  # past the notice interval
    gcs.take()
    vehicle.receive_mavlink(request_version(wrong), gcs.peer)
    assert gcs.take("COMMAND_ACK") == []
    assert any("bad signature on COMMAND_LONG" in t for t in gcs.texts())


def test_forged_timestamp_does_not_lock_out_genuine_signed_commands(world, gcs) -> None:
    turn_signing_on(world, gcs)
    vehicle = world.vehicle
    forger = signing_gcs_codec(bytes(32 * [9]), T0_10US + 3 * HOURS_10US)
    vehicle.receive_mavlink(request_version(forger), gcs.peer)
    assert gcs.take("COMMAND_ACK") == []
    genuine = signing_gcs_codec()
    accepted = 0
    for _ in range(10):
        vehicle.receive_mavlink(request_version(genuine), gcs.peer)
        world.run_s(0.01)
        accepted += sum(a.result == 0 for a in gcs.take("COMMAND_ACK"))
    assert accepted == 10


def test_key_persisted_beside_the_params_and_used_after_a_restart(tmp_path) -> None:
    params = tmp_path / "vehicle.params"
    first = make_vehicle(params_path=params)
    gcs = Gcs(first)
    gcs.send(gcs.mav.setup_signing_encode(1, 1, list(KEY), T0_10US), trusted=True)
    first.close()
    key_file = tmp_path / "vehicle.signing"
    assert key_file.exists() and key_file.stat().st_mode & 0o077 == 0  # owner only

    floor = T0_10US + HOURS_10US  # the shell's wall clock, an hour after the key was set
    second = Vehicle(
        VehicleConfig(sysid=1, origin=ORIGIN, params_path=params, signing_floor_10us=floor),
        core=contract_core(),
    )
    assert second.endpoint.signing.enabled
    second.receive_mavlink(request_version(dialect.codec(245, 190)), ("127.0.0.1", 14540))
    assert acks_for(second, ("127.0.0.1", 14540)) == []
    # A GCS whose clock says now (the floor) checks what the vehicle signs: the answer is
    # signed with the same key and a timestamp it accepts (not older than the floor).
    rx = signing_gcs_codec(timestamp=floor)
    rx.signing.sign_outgoing = False
    second.receive_mavlink(request_version(signing_gcs_codec(timestamp=floor)), ("h", 1))
    parsed: list[Any] = []
    for _p, data in second.take_outgoing():
        parsed += rx.parse_buffer(data) or []
    assert [m.result for m in parsed if m.get_type() == "COMMAND_ACK"] == [0]
    assert parsed and all(m.get_signed() for m in parsed)


def test_bad_key_file_is_a_clear_error(tmp_path) -> None:
    (tmp_path / "vehicle.signing").write_text('{"key": "zz", "timestamp_10us": 5}')
    with pytest.raises(ValueError, match="signing key file"):
        make_vehicle(params_path=tmp_path / "vehicle.params")


def test_signing_key_never_changes_while_armed(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
    gcs.send(gcs.mav.setup_signing_encode(1, 1, list(KEY), T0_10US), trusted=True)
    assert not world.vehicle.endpoint.signing.enabled
    assert any("armed" in t for t in gcs.texts())


def test_all_zero_key_turns_signing_off(world, gcs) -> None:
    turn_signing_on(world, gcs)
    signer = signing_gcs_codec()
    off = signer.setup_signing_encode(1, 1, [0] * 32, 0)
    world.vehicle.receive_mavlink(off.pack(signer), gcs.peer, trusted=True)
    assert not world.vehicle.endpoint.signing.enabled


def test_lost_key_recovered_only_over_a_trusted_link(world, gcs) -> None:
    """An owner who lost the key clears it with an unsigned SETUP_SIGNING over a trusted link;
    the same packet from an untrusted one changes nothing."""
    turn_signing_on(world, gcs)
    clear = gcs.mav.setup_signing_encode(1, 1, [0] * 32, 0).pack(gcs.mav)
    world.vehicle.receive_mavlink(clear, ("192.0.2.7", 14550))  # an untrusted host
    assert world.vehicle.endpoint.signing.enabled
    world.vehicle.receive_mavlink(clear, gcs.peer, trusted=True)
    assert not world.vehicle.endpoint.signing.enabled
