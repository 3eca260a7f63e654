"""Telemetry message builders: one vehicle snapshot -> the MAVLink messages that report it.

Pure functions of a `TelemetryView`; the endpoint decides when (streams.py) and to whom.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.commander_api import CommanderStatus
from autopilot.guidance.fence import ArenaFence
from autopilot.hal.codec import SONAR_MAX_CM, SONAR_MIN_CM
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.mavlink import mode_info, offboard, units
from autopilot.nav_state import NavState
from autopilot.params import ParamGroup, ParamRegistry, ParamSpec
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from flightcore.modes import FlightMode
from flightcore.rotation import rotate_ned_to_frd

# The cell count is the failsafe's BAT_N_CELLS (0: not monitored, remaining unknown).
TELEMETRY_PARAMS = ParamGroup(
    ParamSpec("BAT_V_EMPTY", 3.5, 2.5, 4.0, "V", "Cell voltage reported as 0 % remaining"),
    ParamSpec("BAT_V_CHARGED", 4.2, 3.8, 4.4, "V", "Cell voltage reported as 100 % remaining"),
)


@dataclass(frozen=True, slots=True)
class SensorHealth:
    """What the sensors did lately (vehicle clock), for SYS_STATUS's bits."""

    imu_ok: bool = False
    mag_present: bool = False
    mag_ok: bool = False
    sonar_present: bool = False
    sonar_ok: bool = False
    mocap_present: bool = False
    mocap_ok: bool = False
    battery_present: bool = False


@dataclass(frozen=True, slots=True)
class TelemetryView:
    """Everything one round of telemetry reports, at t_us (vehicle clock)."""

    t_us: int
    nav: NavState
    status: CommanderStatus
    frame: SensorFrame
    actuators: ActuatorFrame
    sensors: SensorHealth
    origin: GeodeticOrigin
    params: ParamRegistry
    estimator_aligned: bool
    mission_seq_offset: int = 0  # 1 behind an ArduPilot-style home item at MAVLink seq 0
    intended_custom_mode: int = 0  # the mode last asked for; 0 = none asked yet


def home_alt_m(view: TelemetryView) -> float:
    return view.origin.to_geodetic(view.status.home_ned_m)[2]


def battery_remaining_pct(view: TelemetryView) -> int:
    """0..100 from the cell voltage between BAT_V_EMPTY and BAT_V_CHARGED; -1 when unknown."""
    v = view.frame.battery_voltage_v
    p = view.params
    cells = round(p["BAT_N_CELLS"]) if "BAT_N_CELLS" in p else 0
    if not math.isfinite(v) or cells < 1:
        return -1
    span_v = p["BAT_V_CHARGED"] - p["BAT_V_EMPTY"]
    if span_v <= 0.0:
        return -1  # the two ranges overlap: a full cell no higher than an empty one says nothing
    frac = (v / cells - p["BAT_V_EMPTY"]) / span_v
    return round(min(max(frac, 0.0), 1.0) * 100)


def system_status(status: CommanderStatus) -> int:
    if status.terminated:
        return mavlink.MAV_STATE_EMERGENCY
    if status.failsafe:
        return mavlink.MAV_STATE_CRITICAL
    return mavlink.MAV_STATE_ACTIVE if status.armed else mavlink.MAV_STATE_STANDBY


def heartbeat(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    return heartbeat_of(mav, view.status)


def heartbeat_of(mav: mavlink.MAVLink, status: CommanderStatus) -> mavlink.MAVLink_message:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if status.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return mav.heartbeat_encode(
        mavlink.MAV_TYPE_COAXIAL,
        mavlink.MAV_AUTOPILOT_GENERIC,
        base,
        status.mode.custom_mode,
        system_status(status),
    )


_CONTROL_BITS = (
    mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)


def global_position_ok(view: TelemetryView) -> bool:
    """The global position is good: a fresh, fused mocap estimate placed on WGS84 through the
    vehicle's geodetic origin (which it always has). Reported as the GPS bit of SYS_STATUS, the
    bit MAVSDK's is_global_position_ok reads; its stock examples wait for it."""
    return view.sensors.mocap_ok and view.estimator_aligned and view.nav.health.healthy


def fence_ok(view: TelemetryView) -> bool | None:
    """Inside the arena fence (the geofence failsafe's own test); None: no fence declared."""
    p = view.params
    if "GF_RADIUS" not in p:
        return None
    fence = ArenaFence(p["GF_RADIUS"], p["GF_MAX_ALT"], p["GF_MARGIN"])
    return not fence.breached(view.nav.pos_ned_m)


def sys_status(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    s, st = view.sensors, view.status
    present = enabled = health = 0

    def bit(flag: int, is_present: bool, is_enabled: bool, healthy: bool) -> None:
        nonlocal present, enabled, health
        if is_present:
            present |= flag
            if is_enabled:
                enabled |= flag
            if healthy:
                health |= flag

    bit(mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO, True, True, s.imu_ok)
    bit(mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL, True, True, s.imu_ok)
    bit(mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG, s.mag_present, True, s.mag_ok)
    bit(mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION, s.sonar_present, True, s.sonar_ok)
    bit(mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION, s.mocap_present, True, s.mocap_ok)
    bit(mavlink.MAV_SYS_STATUS_SENSOR_GPS, s.mocap_present, True, global_position_ok(view))
    inside = fence_ok(view)
    # Present and enabled always (the arena is a hard limit); healthy while inside. MAVProxy
    # says "fence breach" when the health bit of a present fence is clear.
    bit(mavlink.MAV_SYS_STATUS_GEOFENCE, inside is not None, True, bool(inside))
    bit(mavlink.MAV_SYS_STATUS_AHRS, True, True, view.estimator_aligned and view.nav.health.healthy)
    bit(mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, True, st.armed, not st.terminated)
    bit(
        mavlink.MAV_SYS_STATUS_SENSOR_BATTERY,
        s.battery_present,
        True,
        battery_remaining_pct(view) > 0 or not s.battery_present,
    )
    bit(mavlink.MAV_SYS_STATUS_PREARM_CHECK, True, True, st.prearm_ok)
    present |= _CONTROL_BITS
    health |= _CONTROL_BITS
    if st.armed:
        enabled |= _CONTROL_BITS
    return mav.sys_status_encode(
        present,
        enabled,
        health,
        0,
        units.mv_from_v(view.frame.battery_voltage_v),
        units.ca_from_a(view.frame.battery_current_a),
        battery_remaining_pct(view),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def attitude(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    e, w = view.nav.euler_rad, view.nav.omega_frd_radps
    return mav.attitude_encode(units.ms_from_us(view.t_us), e[0], e[1], e[2], w[0], w[1], w[2])


def attitude_quaternion(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    q, w = view.nav.q_ned_frd, view.nav.omega_frd_radps
    return mav.attitude_quaternion_encode(
        units.ms_from_us(view.t_us), q[0], q[1], q[2], q[3], w[0], w[1], w[2]
    )


def local_position_ned(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    p, v = view.nav.pos_ned_m, view.nav.vel_ned_mps
    return mav.local_position_ned_encode(
        units.ms_from_us(view.t_us), p[0], p[1], p[2], v[0], v[1], v[2]
    )


def global_position_int(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    lat, lon, alt = view.origin.to_geodetic(view.nav.pos_ned_m)
    v = view.nav.vel_ned_mps
    return mav.global_position_int_encode(
        units.ms_from_us(view.t_us),
        units.deg_e7_from_deg(lat),
        units.deg_e7_from_deg(lon),
        units.mm_from_m(alt),
        units.mm_from_m(alt - home_alt_m(view)),
        units.cmps_from_mps(v[0]),
        units.cmps_from_mps(v[1]),
        units.cmps_from_mps(v[2]),
        units.heading_cdeg_from_rad(view.nav.yaw_rad),
    )


def gps_global_origin(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    return gps_global_origin_of(mav, view.origin, view.t_us)


def gps_global_origin_of(mav: mavlink.MAVLink, origin: GeodeticOrigin, t_us: int):
    return mav.gps_global_origin_encode(
        units.deg_e7_from_deg(origin.lat_deg),
        units.deg_e7_from_deg(origin.lon_deg),
        units.mm_from_m(origin.alt_m),
        int(t_us),
    )


def home_position(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    home = view.status.home_ned_m
    lat, lon, alt = view.origin.to_geodetic(home)
    return mav.home_position_encode(
        units.deg_e7_from_deg(lat),
        units.deg_e7_from_deg(lon),
        units.mm_from_m(alt),
        home[0],
        home[1],
        home[2],
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        int(view.t_us),
    )


def system_time(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    """The vehicle clock from boot, sent before the estimator has aligned too, so a GCS knows
    the vehicle's (simulated) time from the first second. The vehicle has no UNIX time: 0."""
    return mav.system_time_encode(0, units.ms_from_us(view.t_us))


def extended_sys_state(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    return mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, int(view.status.landed))


def vfr_hud(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    v = view.nav.vel_ned_mps
    ground_mps = float(math.hypot(v[0], v[1]))
    act = view.actuators
    throttle = round(50.0 * (act.motor_upper + act.motor_lower)) if act.armed else 0
    alt = view.origin.to_geodetic(view.nav.pos_ned_m)[2]
    # Indoors the air is still: airspeed is the ground speed.
    return mav.vfr_hud_encode(
        ground_mps, ground_mps, units.heading_deg_from_rad(view.nav.yaw_rad), throttle, alt, -v[2]
    )


def battery_status(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    cells = [units.UINT16_MAX] * 10
    cells[0] = units.mv_from_v(view.frame.battery_voltage_v)  # the pack as one "cell" (no taps)
    return mav.battery_status_encode(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LIPO,
        units.INT16_MAX,
        cells,
        units.ca_from_a(view.frame.battery_current_a),
        -1,
        -1,
        battery_remaining_pct(view),
    )


def distance_sensor(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message | None:
    r = view.frame.sonar_range_m
    if r is None or not math.isfinite(r):
        return None
    return mav.distance_sensor_encode(
        units.ms_from_us(view.t_us),
        SONAR_MIN_CM,
        SONAR_MAX_CM,
        units.cm_from_m(r),
        mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND,
        0,
        mavlink.MAV_SENSOR_ROTATION_PITCH_270,
        255,
    )


def mission_current(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    return mission_current_of(mav, view.status, view.mission_seq_offset)


def mission_current_of(
    mav: mavlink.MAVLink, st: CommanderStatus, seq_offset: int = 0
) -> mavlink.MAVLink_message:
    """MISSION_CURRENT in MAVLink seqs (commander seq + seq_offset).

    A finished mission is COMPLETE whatever the mode, with seq left on its last item: MAVSDK
    counts a mission finished only when the current item is the last one (PX4 does the same)."""
    done = st.mission_count > 0 and st.mission_current >= st.mission_count
    if st.mission_count == 0:
        state = mavlink.MISSION_STATE_NO_MISSION
    elif done:
        state = mavlink.MISSION_STATE_COMPLETE
    elif st.mode is FlightMode.MISSION:
        state = mavlink.MISSION_STATE_ACTIVE
    elif st.mission_current > 0:
        state = mavlink.MISSION_STATE_PAUSED
    else:
        state = mavlink.MISSION_STATE_NOT_STARTED
    current = st.mission_count - 1 if done else st.mission_current
    seq = max(current, 0) + seq_offset
    total = st.mission_count + seq_offset if st.mission_count else 0
    return mav.mission_current_encode(seq, total, state, 1 if st.mode is FlightMode.MISSION else 0)


def position_target_local_ned(mav: mavlink.MAVLink, view: TelemetryView):
    sp = view.status.setpoint
    if sp is None or sp.idle:
        return None
    mask = offboard.target_type_mask(sp)
    if mask & 0x1FF == 0x1FF:
        return None  # an attitude or rate setpoint: nothing a local position target can show

    def vec(v: np.ndarray | None) -> tuple[float, float, float]:
        return (0.0, 0.0, 0.0) if v is None else (float(v[0]), float(v[1]), float(v[2]))

    p, v, a = vec(sp.pos_ned_m), vec(sp.vel_ned_mps), vec(sp.accel_ned_mps2)
    return mav.position_target_local_ned_encode(
        units.ms_from_us(view.t_us),
        mavlink.MAV_FRAME_LOCAL_NED,
        mask,
        *p,
        *v,
        *a,
        sp.yaw_rad or 0.0,
        sp.yaw_rate_radps or 0.0,
    )


def estimator_status(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    nav, h = view.nav, view.nav.health
    flags = 0
    att_ok = view.estimator_aligned and bool(np.all(np.isfinite(nav.att_var_rad2)))
    vel_ok = bool(np.all(np.isfinite(nav.vel_var_m2ps2)))
    pos_ok = bool(np.all(np.isfinite(nav.pos_var_m2))) and h.converged
    if att_ok:
        flags |= mavlink.ESTIMATOR_ATTITUDE
    if vel_ok and view.estimator_aligned:
        flags |= mavlink.ESTIMATOR_VELOCITY_HORIZ | mavlink.ESTIMATOR_VELOCITY_VERT
    if pos_ok and view.estimator_aligned:
        flags |= mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS
        flags |= mavlink.ESTIMATOR_POS_VERT_ABS
    if view.sensors.sonar_ok:
        flags |= mavlink.ESTIMATOR_POS_VERT_AGL
    horiz_acc = math.sqrt(nav.pos_var_m2[0] + nav.pos_var_m2[1]) if pos_ok else math.inf
    vert_acc = math.sqrt(nav.pos_var_m2[2]) if pos_ok else math.inf
    return mav.estimator_status_encode(
        int(view.t_us),
        flags,
        0.0,
        h.mocap_ratio,
        h.mocap_ratio,
        h.mag_ratio,
        h.sonar_ratio,
        0.0,
        horiz_acc,
        vert_acc,
    )


def _upper_triangle(diag: np.ndarray) -> list[float]:
    """A 6x6 covariance with this diagonal as MAVLink's 21-element row-major upper triangle;
    NaN in the first element (MAVLink's 'unknown') when any variance is unknown."""
    out = [0.0] * 21
    if not np.all(np.isfinite(diag)):
        out[0] = math.nan
        return out
    k = 0
    for i in range(6):
        for j in range(i, 6):
            out[k] = float(diag[i]) if i == j else 0.0
            k += 1
    return out


def odometry(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message:
    nav = view.nav
    p, q, w = nav.pos_ned_m, nav.q_ned_frd, nav.omega_frd_radps
    # child frame BODY_FRD: velocity in body axes, as the message defines.
    v_frd = rotate_ned_to_frd(q, nav.vel_ned_mps)
    pose_var = np.concatenate([nav.pos_var_m2, nav.att_var_rad2])
    # Rate variance is not estimated; unknown rates would poison the block, so the velocity block
    # carries linear velocity variance (rotated axes have the same trace) and zeros for rates.
    vel_var = np.concatenate([nav.vel_var_m2ps2, np.zeros(3)])
    return mav.odometry_encode(
        int(view.t_us),
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        p[0],
        p[1],
        p[2],
        [float(c) for c in q],
        v_frd[0],
        v_frd[1],
        v_frd[2],
        w[0],
        w[1],
        w[2],
        _upper_triangle(pose_var),
        _upper_triangle(vel_var),
        0,
        mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT,
        100 if nav.health.healthy else 0,
    )


def current_mode(mav: mavlink.MAVLink, view: TelemetryView):
    return current_mode_of(mav, view.status, view.intended_custom_mode)


def current_mode_of(mav: mavlink.MAVLink, st: CommanderStatus, intended: int = 0):
    if not hasattr(mav, "current_mode_encode"):
        return None
    return mav.current_mode_encode(
        st.mode.standard_mode, st.mode.custom_mode, intended or st.mode.custom_mode
    )


def available_modes_monitor(mav: mavlink.MAVLink, view: TelemetryView):
    if not hasattr(mav, "available_modes_monitor_encode"):
        return None
    return mav.available_modes_monitor_encode(0)


def available_modes(mav: mavlink.MAVLink, index: int = 0) -> list[mavlink.MAVLink_message]:
    """AVAILABLE_MODES for one mode (index 1..n) or all (index 0); [] when the dialect lacks it."""
    if not hasattr(mav, "available_modes_encode"):
        return []
    modes = mode_info.AVAILABLE_MODES
    n = len(modes)
    picks = range(1, n + 1) if index == 0 else [index]
    out: list[mavlink.MAVLink_message] = []
    for i in picks:
        if not 1 <= i <= n:
            raise ValueError(f"mode index {i} outside 1..{n}")
        m = modes[i - 1]
        out.append(
            mav.available_modes_encode(
                n,
                i,
                m.standard_mode,
                m.custom_mode,
                mode_info.mode_properties(m),
                m.display_name.encode(),
            )
        )
    return out


Builder = Callable[[mavlink.MAVLink, TelemetryView], "mavlink.MAVLink_message | None"]


def _when_aligned(build: Builder) -> Builder:
    """Before the estimator's alignment there is no attitude or position to report: an identity
    attitude at the arena origin would be a lie that ground stations draw on their maps."""

    def gated(mav: mavlink.MAVLink, view: TelemetryView) -> mavlink.MAVLink_message | None:
        return build(mav, view) if view.estimator_aligned else None

    gated.__doc__ = build.__doc__
    return gated


BUILDERS: dict[int, Builder] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: _when_aligned(attitude),
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _when_aligned(attitude_quaternion),
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _when_aligned(local_position_ned),
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _when_aligned(global_position_int),
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: _when_aligned(vfr_hud),
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: distance_sensor,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: estimator_status,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: _when_aligned(odometry),
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    mavlink.MAVLINK_MSG_ID_CURRENT_MODE: current_mode,
    mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES_MONITOR: available_modes_monitor,
}
