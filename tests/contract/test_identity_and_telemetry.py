"""The vehicle's identity and telemetry, as MAVSDK, MAVProxy and QGC read them
(docs/mavlink_contract.md "Identity" and "Sent by the vehicle")."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import Counter

import numpy as np
import pytest

from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from flightcore.modes import FlightMode
from tests.contract.harness import ORIGIN, REST_POS_NED_M, Gcs, RestingWorld, make_vehicle

pytestmark = pytest.mark.contract


def test_heartbeat_identity_and_rate_on_sim_time(world, gcs) -> None:
    world.run_s(10.0)
    beats = gcs.take("HEARTBEAT")
    # 1 Hz on the vehicle clock: 10 s of simulated time give 10 heartbeats (+-1 for phase).
    assert 9 <= len(beats) <= 11
    hb = beats[-1]
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == mavlink.MAV_TYPE_COAXIAL
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert FlightMode.from_custom_mode(hb.custom_mode) is FlightMode.HOLD
    assert hb.custom_mode == (4 << 16 | 3 << 24)


def test_stream_rates_follow_the_contract(world, gcs) -> None:
    world.run_s(4.0)
    n = Counter(m.get_type() for m in gcs.take())
    per_s = {k: v / 4.0 for k, v in n.items()}
    assert 1.0 <= per_s["SYS_STATUS"] <= 2.5
    for k in ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"):
        assert 10.0 <= per_s[k] <= 50.0, k
    assert 5.0 <= per_s["GLOBAL_POSITION_INT"] <= 10.5
    assert 1.0 <= per_s["EXTENDED_SYS_STATE"] <= 5.0
    for k in ("VFR_HUD", "BATTERY_STATUS", "DISTANCE_SENSOR"):
        assert 0.75 <= per_s[k] <= 10.5, k
    assert 0.75 <= per_s["MISSION_CURRENT"] <= 1.5
    assert per_s["ESTIMATOR_STATUS"] >= 1.0 and per_s["ODOMETRY"] >= 1.0
    # Disarmed and idle: no active setpoint, so no target is reported.
    assert "POSITION_TARGET_LOCAL_NED" not in n


def test_never_the_qgc_identity(world, gcs) -> None:
    world.run_s(1.0)
    for m in gcs.take():
        assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 1)


def test_sys_status_bits_are_truthful(world, gcs) -> None:
    world.run_s(1.0)
    s = gcs.take("SYS_STATUS")[-1]
    present, enabled, health = (
        s.onboard_control_sensors_present,
        s.onboard_control_sensors_enabled,
        s.onboard_control_sensors_health,
    )
    for bit in (
        mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO,
        mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
        mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG,
        mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION,
        mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION,
        mavlink.MAV_SYS_STATUS_SENSOR_BATTERY,
        mavlink.MAV_SYS_STATUS_PREARM_CHECK,
        mavlink.MAV_SYS_STATUS_AHRS,
        # The global position (mocap through the geodetic origin), which MAVSDK's
        # is_global_position_ok reads from the GPS bit.
        mavlink.MAV_SYS_STATUS_SENSOR_GPS,
        # The arena fence: present, enabled, and healthy while inside (no MAVProxy alarm).
        mavlink.MAV_SYS_STATUS_GEOFENCE,
    ):
        assert present & bit and enabled & bit and health & bit, hex(bit)
    motors = mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    assert present & motors and not enabled & motors  # disarmed
    assert s.voltage_battery == 11800 and s.current_battery == 40
    assert 0 <= s.battery_remaining <= 100

    # Mocap stops: after the timeout the vision bit turns unhealthy, and arming is refused.
    world.mocap = False
    world.run_s(1.5)
    s = gcs.take("SYS_STATUS")[-1]
    vision = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    assert s.onboard_control_sensors_present & vision
    assert not s.onboard_control_sensors_health & vision
    assert not s.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert not s.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_GPS


def test_geofence_bit_clears_outside_the_arena(world, gcs) -> None:
    world.vehicle.params.set("GF_RADIUS", 0.5)  # the resting pose (0.56 m out) is now outside
    world.run_s(1.1)
    s = gcs.take("SYS_STATUS")[-1]
    fence = mavlink.MAV_SYS_STATUS_GEOFENCE
    assert s.onboard_control_sensors_present & fence and s.onboard_control_sensors_enabled & fence
    assert not s.onboard_control_sensors_health & fence


def test_no_mocap_ever_means_vision_absent() -> None:
    v = make_vehicle()
    w = RestingWorld(v, mocap=False)
    g = Gcs(v)
    w.run_s(1.0)
    s = g.take("SYS_STATUS")[-1]
    assert not s.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION


def test_positions_agree_local_global_and_origin(world, gcs) -> None:
    world.run_s(1.0)
    local = gcs.take("LOCAL_POSITION_NED")[-1]
    glob = gcs.take("GLOBAL_POSITION_INT")[-1]
    pos = np.array([local.x, local.y, local.z])
    assert np.allclose(pos, REST_POS_NED_M, atol=0.02)  # the estimate follows the mocap fixes
    lat, lon, alt = ORIGIN.to_geodetic(pos)
    assert glob.lat == pytest.approx(lat * 1e7, abs=2) and glob.lon == pytest.approx(
        lon * 1e7, abs=2
    )
    assert glob.alt == pytest.approx(alt * 1000, abs=25)
    # Home is at the arena origin until arming: relative altitude is the height above it.
    assert glob.relative_alt == pytest.approx(-local.z * 1000, abs=25)
    assert 0 <= glob.hdg < 36000
    origin = gcs.take("GPS_GLOBAL_ORIGIN")
    home = gcs.take("HOME_POSITION")
    world.vehicle.receive_mavlink(
        gcs.mav.command_long_encode(
            1,
            1,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            0,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION,
            0,
            0,
            0,
            0,
            0,
            0,
        ).pack(gcs.mav),
        gcs.peer,
    )
    home = gcs.take("HOME_POSITION")
    assert len(home) == 1 and gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == 0
    assert home[0].latitude == round(ORIGIN.lat_deg * 1e7)
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    origin = gcs.take("GPS_GLOBAL_ORIGIN")
    assert len(origin) == 1 and origin[0].altitude == round(ORIGIN.alt_m * 1000)
    gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE)


def test_attitude_quaternion_and_odometry_agree(world, gcs) -> None:
    world.run_s(0.5)
    att = gcs.take("ATTITUDE")[-1]
    q = gcs.take("ATTITUDE_QUATERNION")[-1]
    odo = gcs.take("ODOMETRY")[-1]
    # Resting level: roll and pitch near zero; quaternion and Euler say the same yaw.
    assert abs(att.roll) < 0.02 and abs(att.pitch) < 0.02
    yaw_q = math.atan2(2 * (q.q1 * q.q4 + q.q2 * q.q3), 1 - 2 * (q.q3**2 + q.q4**2))
    assert yaw_q == pytest.approx(att.yaw, abs=0.01)
    assert odo.frame_id == mavlink.MAV_FRAME_LOCAL_NED
    assert odo.child_frame_id == mavlink.MAV_FRAME_BODY_FRD
    # Covariance diagonal of position: the estimator's variances, small with mocap.
    assert 0 < odo.pose_covariance[0] < 0.01 and 0 < odo.pose_covariance[6] < 0.01
    est = gcs.take("ESTIMATOR_STATUS")[-1]
    assert est.flags & mavlink.ESTIMATOR_ATTITUDE and est.flags & mavlink.ESTIMATOR_POS_HORIZ_ABS
    assert 0 < est.pos_horiz_accuracy < 0.2


def test_extended_sys_state_vfr_battery_distance(world, gcs) -> None:
    world.run_s(1.0)
    assert gcs.take("EXTENDED_SYS_STATE")[-1].landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    hud = gcs.take("VFR_HUD")[-1]
    assert hud.throttle == 0 and abs(hud.climb) < 0.1
    assert hud.alt == pytest.approx(ORIGIN.alt_m + 0.06, abs=0.05)
    bat = gcs.take("BATTERY_STATUS")[-1]
    assert bat.voltages[0] == 11800 and bat.current_battery == 40
    d = gcs.take("DISTANCE_SENSOR")[-1]
    assert d.min_distance == 3 and d.max_distance == 600
    assert d.orientation == mavlink.MAV_SENSOR_ROTATION_PITCH_270
    assert 3 <= d.current_distance <= 9


def test_autopilot_version_on_both_requests(world, gcs) -> None:
    for command, params in (
        (mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)),
        (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,)),
    ):
        gcs.command_long(command, *params)
        versions = gcs.take("AUTOPILOT_VERSION")
        assert len(versions) == 1
        assert gcs.ack(command).result == mavlink.MAV_RESULT_ACCEPTED
        caps = versions[0].capabilities
        for bit in (
            mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
            mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
            mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
            mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
            mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
        ):
            assert caps & bit, hex(bit)
        assert not caps & mavlink.MAV_PROTOCOL_CAPABILITY_FTP
        assert not caps & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        assert not caps & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        assert versions[0].flight_sw_version != 0 and versions[0].uid != 0


def test_request_message_of_unknown_id_is_denied(world, gcs) -> None:
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, 9999)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_DENIED


def test_message_interval_set_get_and_disable(world, gcs) -> None:
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 100_000)  # 10 Hz
    assert gcs.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_ACCEPTED
    world.run_s(2.0)
    assert 19 <= len(gcs.take("ATTITUDE")) <= 21
    gcs.command_long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert gcs.take("MESSAGE_INTERVAL")[0].interval_us == 100_000
    gcs.ack(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL)
    gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1)
    gcs.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
    world.run_s(1.0)
    assert gcs.take("ATTITUDE") == []
    gcs.command_long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert gcs.take("MESSAGE_INTERVAL")[0].interval_us == -1
    gcs.ack(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL)
    # Heartbeat stays at 1 Hz whatever is asked; a message we never send reports 0.
    gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_HEARTBEAT, -1)
    assert gcs.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_DENIED
    gcs.command_long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_RAW_IMU)
    assert gcs.take("MESSAGE_INTERVAL")[0].interval_us == 0
    # Out of range: refused, rate unchanged.
    gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 10)
    assert gcs.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_DENIED
    gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 0)  # back to default
    gcs.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
    world.run_s(1.0)
    assert 19 <= len(gcs.take("ATTITUDE")) <= 21


def test_request_data_stream(world, gcs) -> None:
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 2, 1))
    world.run_s(2.0)
    assert 3 <= len(gcs.take("GLOBAL_POSITION_INT")) <= 5
    gcs.take()
    gcs.send(gcs.mav.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_ALL, 0, 0))
    world.run_s(1.0)
    kinds = {m.get_type() for m in gcs.take()}
    assert "ATTITUDE" not in kinds and "GLOBAL_POSITION_INT" not in kinds
    assert "HEARTBEAT" in kinds


def test_ping_and_timesync(world, gcs) -> None:
    gcs.send(gcs.mav.ping_encode(123456, 77, 0, 0))
    pong = gcs.take("PING")
    assert len(pong) == 1 and pong[0].seq == 77 and pong[0].time_usec == 123456
    assert (pong[0].target_system, pong[0].target_component) == (245, 190)
    gcs.send(gcs.mav.timesync_encode(0, 987654321))
    ts = gcs.take("TIMESYNC")
    assert len(ts) == 1 and ts[0].ts1 == 987654321
    assert ts[0].tc1 == world.t_us * 1000  # vehicle clock in ns
    gcs.send(gcs.mav.timesync_encode(5, 987654321))  # an answer, not a request: no reply
    assert gcs.take("TIMESYNC") == []


def test_ftp_is_nacked_at_once(world, gcs) -> None:
    payload = [0] * 251
    payload[0:2] = [5, 0]  # seq 5
    payload[3] = 4  # OpenFileRO
    gcs.send(gcs.mav.file_transfer_protocol_encode(0, 1, 1, payload))
    nak = gcs.take("FILE_TRANSFER_PROTOCOL")
    assert len(nak) == 1
    p = nak[0].payload
    assert p[0] | p[1] << 8 == 6 and p[3] == 129 and p[5] == 4 and p[4] == 1
    assert nak[0].target_system == 245


def test_available_and_current_modes(world, gcs) -> None:
    """What QGC's generic plugin reads: every mode, FLOCK included (the dialect carries
    development.xml's AVAILABLE_MODES / CURRENT_MODE / AVAILABLE_MODES_MONITOR)."""
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, 0)
    modes = gcs.take("AVAILABLE_MODES")
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == 0
    n = len(FlightMode)
    assert len(modes) == n and {m.number_modes for m in modes} == {n}
    assert sorted(m.mode_index for m in modes) == list(range(1, n + 1))
    assert {m.custom_mode for m in modes} == {f.custom_mode for f in FlightMode}
    by_name = {m.mode_name: m for m in modes}
    assert by_name["Flock"].custom_mode == FlightMode.FLOCK.custom_mode
    assert by_name["Hold"].standard_mode == mavlink.MAV_STANDARD_MODE_POSITION_HOLD
    assert by_name["Land"].standard_mode == mavlink.MAV_STANDARD_MODE_LAND
    assert by_name["Mission"].standard_mode == mavlink.MAV_STANDARD_MODE_MISSION
    # Standard modes are unambiguous: DO_SET_STANDARD_MODE can name each one.
    standard = [m.standard_mode for m in modes if m.standard_mode]
    assert len(standard) == len(set(standard))
    # One mode by index.
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, 3)
    (one,) = gcs.take("AVAILABLE_MODES")
    assert one.mode_index == 3
    gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE)
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, 99)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_DENIED

    world.run_s(3.0)
    assert gcs.take("CURRENT_MODE")[-1].custom_mode == FlightMode.HOLD.custom_mode
    assert gcs.take("AVAILABLE_MODES_MONITOR")
    # A mode change shows in CURRENT_MODE at once, with what was asked for.
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, 1, 2)  # ALTCTL
    gcs.ack(mavlink.MAV_CMD_DO_SET_MODE)
    world.run_s(0.01)
    (cur,) = gcs.take("CURRENT_MODE")
    assert cur.custom_mode == cur.intended_custom_mode == FlightMode.ALTCTL.custom_mode
    assert cur.standard_mode == mavlink.MAV_STANDARD_MODE_ALTITUDE_HOLD
    # Refused (flock mode is a later issue): flown and intended differ, and CURRENT_MODE says so.
    gcs.command_long(mavlink.MAV_CMD_DO_SET_MODE, 1, FlightMode.FLOCK.custom_mode)
    assert gcs.ack(mavlink.MAV_CMD_DO_SET_MODE).result == mavlink.MAV_RESULT_DENIED
    world.run_s(0.01)
    (cur,) = gcs.take("CURRENT_MODE")
    assert cur.custom_mode == FlightMode.ALTCTL.custom_mode
    assert cur.intended_custom_mode == FlightMode.FLOCK.custom_mode


def test_origin_can_be_set_when_disarmed(world, gcs) -> None:
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 473000000, 85000000, 500000, 0))
    origin = gcs.take("GPS_GLOBAL_ORIGIN")
    assert origin and origin[-1].latitude == 473000000
    assert world.vehicle.endpoint.origin == GeodeticOrigin(47.3, 8.5, 500.0)
    world.run_s(0.5)
    glob = gcs.take("GLOBAL_POSITION_INT")[-1]
    assert glob.lat == pytest.approx(473000000 + REST_POS_NED_M[0] / 111_200 * 1e7, abs=20)


def test_runs_are_deterministic_on_the_vehicle_clock() -> None:
    """Same seed, same inputs: byte-identical MAVLink out (no wall clock leaks into the core)."""

    def run() -> list[bytes]:
        v = make_vehicle()
        w = RestingWorld(v, seed=5)
        g = Gcs(v)
        w.run_s(1.5)
        g.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        w.run_s(0.5)
        return [data for _, data in v.take_outgoing()]

    a, b = run(), run()
    assert len(a) > 100 and a == b


def test_one_gap_free_sequence_for_replies_and_telemetry(world, gcs) -> None:
    """MAVProxy and QGC count sequence gaps as lost packets."""
    for _ in range(20):
        gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
        world.run_s(0.05)
    seqs = [m.get_seq() for m in gcs.take()]
    assert len(seqs) > 100
    assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(seqs))


def test_no_position_or_attitude_before_alignment() -> None:
    v = make_vehicle()
    w = RestingWorld(v)
    g = Gcs(v)
    w.run_s(0.5)  # shorter than the estimator's ground alignment
    assert not v.estimator.aligned
    kinds = {m.get_type() for m in g.take()}
    assert {"HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE"} <= kinds
    assert not kinds & {"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE", "ODOMETRY"}
    g.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    assert g.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_DENIED


def test_a_non_finite_estimate_skips_reports_instead_of_crashing(world, gcs) -> None:
    """If the estimate ever goes NaN, the integer-field reports are skipped; the loop goes on."""
    est = world.vehicle.estimator
    real = est.nav_state

    def broken():
        nav = real()
        return dataclasses.replace(
            nav, pos_ned_m=np.full(3, np.nan), vel_ned_mps=np.full(3, np.nan)
        )

    est.nav_state = broken
    world.run_s(1.0)
    kinds = {m.get_type() for m in gcs.take()}
    assert "HEARTBEAT" in kinds and "GLOBAL_POSITION_INT" not in kinds
    assert world.vehicle.endpoint.telemetry_skipped > 0
