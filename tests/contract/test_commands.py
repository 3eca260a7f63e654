"""Commands (COMMAND_LONG and COMMAND_INT): every one addressed to us gets a COMMAND_ACK with the
right result, and does what it says (docs/mavlink_contract.md "Answered by the vehicle")."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dialect
from dialect import mavlink
from flightcore.modes import FlightMode
from tests.contract.harness import ORIGIN, REST_POS_NED_M

pytestmark = pytest.mark.contract

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


def arm(gcs, world) -> None:
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    world.run_s(0.1)


def test_arm_disarm_and_heartbeat_shows_it(world, gcs) -> None:
    arm(gcs, world)
    world.run_s(1.0)
    hb = gcs.take("HEARTBEAT")[-1]
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    assert any(a.armed for a in world.acts[-10:])
    # MAVProxy disarms with target component 0 (broadcast): ours too.
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, target=(1, 0))
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    world.run_s(1.1)
    assert not gcs.take("HEARTBEAT")[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert not world.acts[-1].armed and world.acts[-1].motor_upper == 0.0
    texts = [m.text for m in gcs.take("STATUSTEXT")]
    assert "Armed" in texts and "Disarmed" in texts


def test_arm_refused_with_reason_and_forced(world, gcs) -> None:
    world.mocap = False
    world.run_s(1.5)
    gcs.take()
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == DENIED
    assert any("PREARM" in m.text for m in gcs.take("STATUSTEXT"))
    assert not world.vehicle.commander.status().armed
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    assert world.vehicle.commander.status().armed


def test_a_resend_of_a_command_carried_out_hears_the_first_answer(world, gcs) -> None:
    """The ACK of an accepted take-off is lost; before the resend arrives the vehicle is
    disarmed (by another GCS here, by its own landing in the arena)."""
    from tests.contract.harness import Gcs

    takeoff = (mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 1.5)
    arm(gcs, world)
    gcs.command_long(*takeoff)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED
    other = Gcs(world.vehicle, sysid=250, compid=190, peer=("127.0.0.1", 14551))
    other.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    assert other.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    gcs.take()
    gcs.command_long(*takeoff, confirmation=1)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED
    assert not any("refused" in m.text for m in gcs.take("STATUSTEXT"))
    assert not world.vehicle.commander.status().armed  # answered, not carried out again
    # Not a resend: a first transmission, or other params, is judged afresh.
    gcs.command_long(*takeoff[:-1], 1.2, confirmation=2)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == DENIED
    gcs.command_long(*takeoff)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == DENIED
    gcs.command_long(*takeoff, confirmation=1)  # and its resend: the refusal is what it heard
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == DENIED


def test_commands_for_others_are_not_ours(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(2, 1))
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(1, 154))
    assert gcs.take("COMMAND_ACK") == []
    assert not world.vehicle.commander.status().armed


def test_do_set_mode_main_sub_and_whole_custom_mode(world, gcs) -> None:
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, custom, 3)  # POSCTL, PX4 style
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.POSCTL
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, custom, 4, 3)  # AUTO.LOITER
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.HOLD
    # MAVProxy: the whole custom_mode number in param2.
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, custom, FlightMode.ALTCTL.custom_mode)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.ALTCTL
    world.run_s(0.01)
    # The mode change shows in a heartbeat at once, not at the next 1 Hz slot.
    assert gcs.take("HEARTBEAT")[-1].custom_mode == FlightMode.ALTCTL.custom_mode
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, custom, 99)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == DENIED
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, 0, 3)  # no custom flag
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == DENIED
    assert world.vehicle.commander.status().mode is FlightMode.ALTCTL


def test_legacy_set_mode(world, gcs) -> None:
    gcs.send(
        gcs.mav.set_mode_encode(
            1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, FlightMode.POSCTL.custom_mode
        )
    )
    assert gcs.ack(mavlink.MAVLINK_MSG_ID_SET_MODE).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.POSCTL
    gcs.send(
        gcs.mav.set_mode_encode(
            7, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, FlightMode.HOLD.custom_mode
        )
    )  # not for us
    assert gcs.take("COMMAND_ACK") == []


def test_do_set_standard_mode(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_DO_SET_STANDARD_MODE, mavlink.MAV_STANDARD_MODE_ALTITUDE_HOLD)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_STANDARD_MODE).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.ALTCTL
    gcs.command_long(mavlink.MAV_CMD_DO_SET_STANDARD_MODE, mavlink.MAV_STANDARD_MODE_ORBIT)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_STANDARD_MODE).result == DENIED


def test_takeoff_land_rtl(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 1.5)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == DENIED  # not armed
    arm(gcs, world)
    gcs.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 99.0)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == DENIED  # above the arena
    # MAVSDK sends NaN: the MIS_TAKEOFF_ALT parameter decides.
    gcs.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.TAKEOFF
    world.run_s(0.1)
    sp = world.vehicle.commander.status().setpoint
    assert sp is not None and not sp.idle
    assert gcs.take("POSITION_TARGET_LOCAL_NED"), "an active setpoint is reported"
    gcs.command_long(mavlink.MAV_CMD_NAV_LAND)
    assert gcs.ack(mavlink.MAV_CMD_NAV_LAND).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.LAND
    gcs.command_long(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert gcs.ack(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH).result in (ACCEPTED, DENIED)


def test_command_int_reposition_in_global_frames(world, gcs) -> None:
    arm(gcs, world)
    target = np.array([1.0, 2.0, -1.5])
    lat, lon, alt = ORIGIN.to_geodetic(target)
    # Relative altitude: home is where it armed (the resting position).
    rel_alt = alt - ORIGIN.to_geodetic(world.vehicle.commander.status().home_ned_m)[2]
    gcs.send(
        gcs.mav.command_int_encode(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mavlink.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            math.nan,
            round(lat * 1e7),
            round(lon * 1e7),
            rel_alt,
        )
    )
    result = gcs.ack(mavlink.MAV_CMD_DO_REPOSITION).result
    # The commander may refuse on the ground; if it took it, the target is where we said.
    if result == ACCEPTED:
        world.run_s(0.05)
        sp = world.vehicle.commander.status().setpoint
        assert sp is not None
    else:
        assert result == DENIED
        assert gcs.take("STATUSTEXT")


def test_reposition_converts_through_the_origin(world, gcs) -> None:
    """The NED target handed to the commander, checked with a recording wrapper."""
    seen = []
    commander = world.vehicle.commander
    original = commander.reposition

    def record(t_us, pos_ned_m, yaw_rad):
        seen.append((pos_ned_m, yaw_rad))
        return original(t_us, pos_ned_m, yaw_rad)

    commander.reposition = record
    target = np.array([1.0, -2.0, -1.5])
    lat, lon, alt = ORIGIN.to_geodetic(target)
    gcs.send(
        gcs.mav.command_int_encode(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL_INT,
            mavlink.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            90.0,
            round(lat * 1e7),
            round(lon * 1e7),
            alt,
        )
    )
    gcs.ack(mavlink.MAV_CMD_DO_REPOSITION)
    assert np.allclose(seen[-1][0], target, atol=0.02) and seen[-1][1] == pytest.approx(math.pi / 2)
    # COMMAND_LONG: degrees as floats, AMSL altitude; NaN altitude keeps the current one.
    gcs.command_long(mavlink.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, lon, math.nan)
    gcs.ack(mavlink.MAV_CMD_DO_REPOSITION)
    assert np.allclose(seen[-1][0][:2], target[:2], atol=0.25)  # float32 lat/lon
    assert seen[-1][0][2] == pytest.approx(REST_POS_NED_M[2], abs=0.03)
    assert seen[-1][1] is None


def test_condition_yaw_change_speed_home_pause(world, gcs) -> None:
    arm(gcs, world)
    gcs.command_long(mavlink.MAV_CMD_CONDITION_YAW, 90, 30, 1, 0)
    assert gcs.ack(mavlink.MAV_CMD_CONDITION_YAW).result in (ACCEPTED, DENIED)
    gcs.command_long(mavlink.MAV_CMD_CONDITION_YAW, math.nan, 30, 1, 0)
    assert gcs.ack(mavlink.MAV_CMD_CONDITION_YAW).result == DENIED
    gcs.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.8, -1)
    assert gcs.ack(mavlink.MAV_CMD_DO_CHANGE_SPEED).result in (ACCEPTED, DENIED)
    gcs.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, math.inf, -1)
    assert gcs.ack(mavlink.MAV_CMD_DO_CHANGE_SPEED).result == DENIED
    speeds = []
    original = world.vehicle.commander.change_speed
    world.vehicle.commander.change_speed = lambda t, v: speeds.append(v) or original(t, v)
    gcs.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, -2, -1)  # back to the default
    gcs.ack(mavlink.MAV_CMD_DO_CHANGE_SPEED)
    gcs.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, -1, -1)  # no change: not called
    assert gcs.ack(mavlink.MAV_CMD_DO_CHANGE_SPEED).result == ACCEPTED
    assert speeds == [world.vehicle.params.spec("MPC_XY_CRUISE").default]
    target = np.array([0.2, 0.3, 0.0])
    lat, lon, alt = ORIGIN.to_geodetic(target)
    gcs.send(
        gcs.mav.command_int_encode(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL_INT,
            mavlink.MAV_CMD_DO_SET_HOME,
            0,
            0,
            0,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            alt,
        )
    )
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_HOME).result == ACCEPTED
    assert np.allclose(world.vehicle.commander.status().home_ned_m, target, atol=0.01)
    world.run_s(0.01)
    home = gcs.take("HOME_POSITION")  # sent on change
    assert home and home[-1].x == pytest.approx(0.2, abs=0.01)
    # COMMAND_LONG carries lat/lon as float32: 47.4 deg has a 3.8e-6 deg (0.42 m) step there,
    # which is why MAVSDK and QGC send positions with COMMAND_INT.
    gcs.command_long(mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, alt)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_HOME).result == ACCEPTED
    assert np.allclose(world.vehicle.commander.status().home_ned_m, target, atol=0.25)
    gcs.command_long(mavlink.MAV_CMD_DO_SET_HOME, 1)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_HOME).result == ACCEPTED
    gcs.command_long(mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0)
    assert gcs.ack(mavlink.MAV_CMD_DO_PAUSE_CONTINUE).result in (ACCEPTED, DENIED)
    gcs.command_long(mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 7)
    assert gcs.ack(mavlink.MAV_CMD_DO_PAUSE_CONTINUE).result == DENIED


def test_flight_termination(world, gcs) -> None:
    arm(gcs, world)
    gcs.command_long(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 0)
    assert gcs.ack(mavlink.MAV_CMD_DO_FLIGHTTERMINATION).result == DENIED
    gcs.command_long(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1)
    assert gcs.ack(mavlink.MAV_CMD_DO_FLIGHTTERMINATION).result == ACCEPTED
    world.run_s(0.05)
    assert not world.acts[-1].armed and world.acts[-1].motor_lower == 0.0
    world.run_s(1.0)
    assert gcs.take("HEARTBEAT")[-1].system_status in (
        mavlink.MAV_STATE_EMERGENCY,
        mavlink.MAV_STATE_STANDBY,
    )


def test_reboot_only_when_disarmed(world, gcs) -> None:
    arm(gcs, world)
    gcs.command_long(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    assert gcs.ack(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN).result == DENIED
    assert world.vehicle.reboot_requested == 0
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    gcs.command_long(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    assert gcs.ack(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN).result == ACCEPTED
    assert world.vehicle.reboot_requested == 1


def _neighbour_list(gcs, t_us: int, *sysids: int) -> None:
    """One relay frame naming these vehicles, measured at t_us (as the tracking relay, system
    251, sends it)."""
    relay = dialect.codec(251, 197)
    n = len(sysids)
    pad = [0] * (8 - n)
    msg = relay.us_neighbor_list_encode(
        t_us, 1, 0, 1, n, [*sysids, *pad], [1.0] * n + pad, [0.0] * n + pad, [-1.0] * n + pad,
        [0.0] * 8, [0.0] * 8, [0.0] * 8, [0] * 8, [0] * 8,
        [mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID] * n + pad,
    )  # fmt: skip
    gcs.send_raw(msg.pack(relay))


def test_flock_offset_kept_for_the_flock_mode(world, gcs) -> None:
    # A leader must be a vehicle this one hears: before vehicle 3 is in the relay's list, no.
    gcs.command_long(mavlink.MAV_CMD_US_FLOCK_OFFSET, 1, 3, 0, 0, 1.0, 0, 0)
    assert gcs.ack(mavlink.MAV_CMD_US_FLOCK_OFFSET).result == DENIED
    assert "flock leader 3 not heard" in gcs.texts()
    _neighbour_list(gcs, world.vehicle.endpoint.now_us(), 3)
    gcs.command_long(
        mavlink.MAV_CMD_US_FLOCK_OFFSET,
        mavlink.US_FLOCK_REFERENCE_LEADER,
        3,
        mavlink.US_FLOCK_YAW_POLICY_FIXED,
        90,
        1.0,
        -0.5,
        -0.2,
    )
    assert gcs.ack(mavlink.MAV_CMD_US_FLOCK_OFFSET).result == ACCEPTED
    off = world.vehicle.flock_offset
    assert off.leader_sysid == 3 and off.yaw_rad == pytest.approx(math.pi / 2)
    assert np.allclose(off.offset_ned_m, [1.0, -0.5, -0.2])
    gcs.command_long(mavlink.MAV_CMD_US_FLOCK_OFFSET, 0, 0, 0, 0, math.nan, 0, 0)
    assert gcs.ack(mavlink.MAV_CMD_US_FLOCK_OFFSET).result == DENIED
    gcs.command_long(mavlink.MAV_CMD_US_FLOCK_OFFSET, 1, 0, 0, 0, 1, 0, 0)  # leader 0
    assert gcs.ack(mavlink.MAV_CMD_US_FLOCK_OFFSET).result == DENIED
    assert world.vehicle.flock_offset == off  # refused ones change nothing


def test_unknown_commands_are_unsupported_never_silent(world, gcs) -> None:
    for command in (mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, 31999):
        gcs.command_long(command)
        assert gcs.ack(command).result == UNSUPPORTED
        gcs.send(gcs.mav.command_int_encode(1, 1, 0, command, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        assert gcs.ack(command).result == UNSUPPORTED


CONTRACT_COMMANDS = (
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HEARTBEAT,)),
    (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,)),
    (mavlink.MAV_CMD_GET_HOME_POSITION, ()),
    (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (mavlink.MAVLINK_MSG_ID_ATTITUDE, 0)),
    (mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, (mavlink.MAVLINK_MSG_ID_ATTITUDE,)),
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0,)),
    (mavlink.MAV_CMD_DO_SET_MODE, (1, 4, 3)),
    (mavlink.MAV_CMD_DO_SET_STANDARD_MODE, (1,)),
    (mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, 1.0)),
    (mavlink.MAV_CMD_NAV_LAND, ()),
    (mavlink.MAV_CMD_DO_LAND_START, ()),
    (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, ()),
    (mavlink.MAV_CMD_MISSION_START, (0, 0)),
    (mavlink.MAV_CMD_DO_REPOSITION, (-1, 0, 0, math.nan, math.nan, math.nan, math.nan)),
    (mavlink.MAV_CMD_DO_CHANGE_SPEED, (1, 1.0, -1)),
    (mavlink.MAV_CMD_CONDITION_YAW, (10, 10, 1, 1)),
    (mavlink.MAV_CMD_DO_SET_HOME, (1,)),
    (mavlink.MAV_CMD_DO_PAUSE_CONTINUE, (1,)),
    (mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (0,)),
    (mavlink.MAV_CMD_US_FLOCK_OFFSET, (0, 0, 0, 0, 0, 0, 0)),
    (mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (0,)),
    (mavlink.MAV_CMD_DO_FLIGHTTERMINATION, (1,)),
)


@pytest.mark.parametrize("as_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
def test_every_contract_command_is_answered_once(world, gcs, as_int) -> None:
    for command, params in CONTRACT_COMMANDS:
        if as_int:
            p = [*params, *([0.0] * (7 - len(params)))]
            x = 0 if math.isnan(p[4]) else int(p[4])
            y = 0 if math.isnan(p[5]) else int(p[5])
            gcs.send(
                gcs.mav.command_int_encode(
                    1,
                    1,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    command,
                    0,
                    0,
                    *p[:4],
                    x,
                    y,
                    p[6],
                )
            )
        else:
            gcs.command_long(command, *params)
        ack = gcs.ack(command)
        assert ack.result in (
            ACCEPTED,
            DENIED,
            mavlink.MAV_RESULT_IN_PROGRESS,
            mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
        ), (command, ack.result)
        assert (ack.target_system, ack.target_component) == (245, 190)
        world.run_s(0.01)


def test_nan_in_unused_params_means_not_given(world, gcs) -> None:
    """MAVSDK v4 fills every unused param with NaN (arm: p2..p7)."""
    nan = math.nan
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan, nan, nan, nan, nan, nan)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    assert world.vehicle.commander.status().armed
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, nan, 4, 3, nan, nan, nan, nan)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == ACCEPTED
    for command in (
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_DO_SET_STANDARD_MODE,
    ):
        gcs.command_long(command, *([nan] * 7))
        assert gcs.ack(command).result == DENIED
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, nan, nan, nan, nan, nan)
    assert gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == ACCEPTED
    assert not world.vehicle.commander.status().armed


def test_get_home_position_as_mavproxy_asks(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_GET_HOME_POSITION)
    assert gcs.ack(mavlink.MAV_CMD_GET_HOME_POSITION).result == ACCEPTED
    assert len(gcs.take("HOME_POSITION")) == 1


def test_do_land_start_flies_the_landing_sequence_or_lands_here(world, gcs) -> None:
    from tests.contract.test_mission_protocol import item_int, upload

    arm(gcs, world)
    gcs.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 1.5)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED
    world.run_s(0.2)
    # No mission: land where we are. MAVProxy's `land` addresses component 0.
    gcs.command_long(mavlink.MAV_CMD_DO_LAND_START, target=(1, 0))
    assert gcs.ack(mavlink.MAV_CMD_DO_LAND_START).result == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.LAND

    items = [
        item_int(gcs, 0, np.array([1.0, 0.0, -1.5])),
        item_int(gcs, 1, np.array([1.0, 1.0, -1.5])),
        item_int(gcs, 2, command=mavlink.MAV_CMD_DO_LAND_START, frame=mavlink.MAV_FRAME_MISSION),
        item_int(gcs, 3, np.array([0.5, 0.5, -1.0])),
        item_int(gcs, 4, np.array([0.5, 0.5, 0.0]), command=mavlink.MAV_CMD_NAV_LAND),
    ]
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    gcs.command_long(mavlink.MAV_CMD_DO_LAND_START, target=(1, 0))
    assert gcs.ack(mavlink.MAV_CMD_DO_LAND_START).result == ACCEPTED
    st = world.vehicle.commander.status()
    # The landing sequence starts at the marker: past it, at the first item after it.
    assert st.mode is FlightMode.MISSION and st.mission_current == 3


def _set_mode_bare(gcs, number: int, base: int = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, sub=0):
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, base, number, sub)
    return gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result


def test_arducopter_numbers_on_the_ground_where_px4_names_no_mode(world, gcs) -> None:
    """MAVProxy's `mode NAME` (bare base mode, ArduCopter's number, param3 0): on the ground PX4's
    reading comes first (MAVSDK), ArduCopter's where PX4's names none of ours."""
    status = world.vehicle.commander.status
    for number, expected in ((0, "STABILIZED"), (5, "HOLD"), (16, "POSCTL"), (4, "HOLD")):
        assert _set_mode_bare(gcs, number) == ACCEPTED, number
        assert status().mode is FlightMode[expected], number
    assert _set_mode_bare(gcs, 3) == ACCEPTED
    assert status().mode is FlightMode.POSCTL  # PX4's POSCTL: the layouts coincide here
    assert _set_mode_bare(gcs, 11) == DENIED  # ArduCopter DRIFT: none of ours
    assert status().mode is FlightMode.POSCTL


def test_arducopter_number_in_the_air(world, gcs) -> None:
    """Airborne, a bare base mode is ArduCopter's layout: `mode RTL` (6) returns, where PX4's
    reading (OFFBOARD) would be refused for want of setpoints. (The resting harness cannot fly;
    TAKEOFF is its airborne state. The MAVProxy SITL test flies every name.)"""
    arm(gcs, world)
    gcs.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 1.5)
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == ACCEPTED
    world.run_s(0.1)
    assert world.vehicle.commander.status().landed.name == "TAKEOFF"
    assert _set_mode_bare(gcs, 6) == ACCEPTED
    assert world.vehicle.commander.status().mode is FlightMode.RETURN
