"""What the GCS knows about one vehicle, updated from the MAVLink messages it sends.

Pure: `VehicleState.apply(msg, rx_time_s)` takes the message and the receive time (seconds on the
GCS's monotonic clock, injected by the caller) and changes nothing else. Arena NED, SI units.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from gcs import mavlink_units as mu
from gcs.modes import mode_name_from_custom_mode

# ESTIMATOR_STATUS flags that a mocap-navigated vehicle needs for position flight.
_EST_NEEDED = (
    mavlink.ESTIMATOR_ATTITUDE | mavlink.ESTIMATOR_VELOCITY_HORIZ | mavlink.ESTIMATOR_POS_HORIZ_REL
)
_EST_ERRORS = mavlink.ESTIMATOR_GPS_GLITCH | mavlink.ESTIMATOR_ACCEL_ERROR
_LANDED_NAMES = {
    mavlink.MAV_LANDED_STATE_UNDEFINED: "UNDEFINED",
    mavlink.MAV_LANDED_STATE_ON_GROUND: "ON_GROUND",
    mavlink.MAV_LANDED_STATE_IN_AIR: "IN_AIR",
    mavlink.MAV_LANDED_STATE_TAKEOFF: "TAKEOFF",
    mavlink.MAV_LANDED_STATE_LANDING: "LANDING",
}
# time_usec is "since boot or since epoch"; above this it is epoch time, no use as sim time.
_MAX_BOOT_TIME_US = 10**13


class SequenceTracker:
    """Counts MAVLink packets lost from one sender by gaps in its 8-bit sequence number."""

    def __init__(self) -> None:
        self.received = 0
        self.lost = 0
        self._last_seq: int | None = None

    def observe(self, seq: int) -> None:
        if self._last_seq is not None:
            gap = (seq - self._last_seq - 1) % 256
            # A gap this large is far likelier a restarted sender or reordering than 200+ losses.
            if gap < 128:
                self.lost += gap
        self._last_seq = seq
        self.received += 1

    @property
    def quality_frac(self) -> float:
        """Fraction of packets that arrived, 0..1 (1.0 before anything is known)."""
        total = self.received + self.lost
        return 1.0 if total == 0 else self.received / total


@dataclass
class StatusText:
    rx_time_s: float
    severity: int
    text: str

    @property
    def severity_name(self) -> str:
        entry = mavlink.enums["MAV_SEVERITY"].get(self.severity)
        return entry.name.removeprefix("MAV_SEVERITY_") if entry else str(self.severity)


@dataclass
class VehicleState:
    """Latest known state of one vehicle (one MAVLink system)."""

    sysid: int
    compid: int = 1
    mav_type: int | None = None
    last_heartbeat_s: float | None = None
    first_seen_s: float | None = None
    custom_mode: int | None = None
    base_mode: int = 0
    system_status: int | None = None
    armed: bool = False
    # Position and motion
    pos_ned_m: tuple[float, float, float] | None = None
    vel_ned_mps: tuple[float, float, float] | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_msl_m: float | None = None
    rel_alt_m: float | None = None
    roll_rad: float | None = None
    pitch_rad: float | None = None
    yaw_rad: float | None = None
    q_wxyz: tuple[float, float, float, float] | None = None
    origin: GeodeticOrigin | None = None
    home_ned_m: tuple[float, float, float] | None = None
    setpoint_pos_ned_m: tuple[float, float, float] | None = None
    # Power
    battery_v: float | None = None
    battery_a: float | None = None
    battery_remaining_frac: float | None = None
    # Health
    sensors_present: int = 0
    sensors_enabled: int = 0
    sensors_health: int = 0
    estimator_flags: int | None = None
    estimator_ratios: dict[str, float] = field(default_factory=dict)
    landed_state: str = "UNDEFINED"
    # Mission
    mission_seq: int | None = None
    mission_total: int | None = None
    mission_state: int | None = None
    mission_reached_seq: int | None = None
    # Time: the vehicle's own clock (sim time in SITL), seconds since its boot.
    vehicle_time_s: float | None = None
    truth_pos_ned_m: tuple[float, float, float] | None = None
    last_statustext: StatusText | None = None
    statustexts: deque[StatusText] = field(default_factory=lambda: deque(maxlen=50))
    link: dict[int, SequenceTracker] = field(default_factory=dict)  # per component id
    msg_counts: dict[str, int] = field(default_factory=dict)
    last_messages: dict[str, Any] = field(default_factory=dict)
    mode_changes: list[tuple[float, str]] = field(default_factory=list)
    _statustext_id: int = 0

    # ---- derived -------------------------------------------------------------------------------
    @property
    def mode_name(self) -> str:
        return "-" if self.custom_mode is None else mode_name_from_custom_mode(self.custom_mode)

    @property
    def link_quality_frac(self) -> float:
        """Share of packets received over all of this system's components, 0..1."""
        received = sum(t.received for t in self.link.values())
        lost = sum(t.lost for t in self.link.values())
        return 1.0 if received + lost == 0 else received / (received + lost)

    @property
    def estimator_health(self) -> str:
        """'OK', 'UNKNOWN' or a short list of problems (missing solutions, ratios >= 1, errors)."""
        if self.estimator_flags is None:
            return "UNKNOWN"
        problems = []
        if self.estimator_flags & _EST_NEEDED != _EST_NEEDED:
            problems.append("no-solution")
        if self.estimator_flags & _EST_ERRORS:
            problems.append("error-flag")
        problems += [f"{k}>1" for k, v in self.estimator_ratios.items() if v >= 1.0]
        return "OK" if not problems else ",".join(problems)

    @property
    def mission_complete(self) -> bool:
        """True when the vehicle says its mission is complete, or it reached the last item."""
        if self.mission_state == mavlink.MISSION_STATE_COMPLETE:
            return True
        return (
            self.mission_total is not None
            and self.mission_total > 0
            and self.mission_reached_seq is not None
            and self.mission_reached_seq >= self.mission_total - 1
        )

    def seconds_since_heartbeat(self, now_s: float) -> float:
        return float("inf") if self.last_heartbeat_s is None else now_s - self.last_heartbeat_s

    # ---- update --------------------------------------------------------------------------------
    def apply(self, msg: Any, rx_time_s: float) -> None:
        """Fold one message from this system into the state. rx_time_s: GCS monotonic seconds."""
        name = msg.get_type()
        if name == "BAD_DATA":
            return
        if self.first_seen_s is None:
            self.first_seen_s = rx_time_s
        compid = msg.get_srcComponent()
        self.link.setdefault(compid, SequenceTracker()).observe(msg.get_seq())
        self.msg_counts[name] = self.msg_counts.get(name, 0) + 1
        self.last_messages[name] = msg
        handler = _HANDLERS.get(name)
        if handler is not None:
            handler(self, msg, rx_time_s)
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None and name != "SET_POSITION_TARGET_LOCAL_NED":
            self.vehicle_time_s = mu.s_from_ms(boot_ms)

    def _heartbeat(self, msg: Any, rx_time_s: float) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS:
            return
        self.compid = msg.get_srcComponent()
        self.mav_type = msg.type
        self.last_heartbeat_s = rx_time_s
        self.base_mode = msg.base_mode
        self.system_status = msg.system_status
        self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if msg.custom_mode != self.custom_mode:
            self.custom_mode = msg.custom_mode
            self.mode_changes.append((rx_time_s, self.mode_name))

    def _local_position(self, msg: Any, _rx: float) -> None:
        self.pos_ned_m = (msg.x, msg.y, msg.z)
        self.vel_ned_mps = (msg.vx, msg.vy, msg.vz)

    def _global_position(self, msg: Any, _rx: float) -> None:
        self.lat_deg = mu.deg_from_dege7(msg.lat)
        self.lon_deg = mu.deg_from_dege7(msg.lon)
        self.alt_msl_m = mu.m_from_mm(msg.alt)
        self.rel_alt_m = mu.m_from_mm(msg.relative_alt)
        if self.vel_ned_mps is None:
            vx, vy, vz = (mu.mps_from_cmps(v) for v in (msg.vx, msg.vy, msg.vz))
            self.vel_ned_mps = (vx, vy, vz)

    def _attitude(self, msg: Any, _rx: float) -> None:
        self.roll_rad, self.pitch_rad, self.yaw_rad = msg.roll, msg.pitch, msg.yaw

    def _attitude_quaternion(self, msg: Any, _rx: float) -> None:
        self.q_wxyz = (msg.q1, msg.q2, msg.q3, msg.q4)

    def _sys_status(self, msg: Any, _rx: float) -> None:
        self.sensors_present = msg.onboard_control_sensors_present
        self.sensors_enabled = msg.onboard_control_sensors_enabled
        self.sensors_health = msg.onboard_control_sensors_health
        if msg.voltage_battery != 0xFFFF:
            self.battery_v = mu.volt_from_mv(msg.voltage_battery)
        if msg.current_battery >= 0:
            self.battery_a = mu.amp_from_ca(msg.current_battery)
        if msg.battery_remaining >= 0:
            self.battery_remaining_frac = msg.battery_remaining / 100.0

    def _battery_status(self, msg: Any, _rx: float) -> None:
        cells_mv = [v for v in msg.voltages if v != 0xFFFF]
        if cells_mv:
            self.battery_v = mu.volt_from_mv(sum(cells_mv))
        if msg.current_battery >= 0:
            self.battery_a = mu.amp_from_ca(msg.current_battery)
        if msg.battery_remaining >= 0:
            self.battery_remaining_frac = msg.battery_remaining / 100.0

    def _estimator_status(self, msg: Any, _rx: float) -> None:
        self.estimator_flags = msg.flags
        self.estimator_ratios = {
            "vel": msg.vel_ratio,
            "pos_h": msg.pos_horiz_ratio,
            "pos_v": msg.pos_vert_ratio,
            "mag": msg.mag_ratio,
            "hagl": msg.hagl_ratio,
        }

    def _extended_sys_state(self, msg: Any, _rx: float) -> None:
        self.landed_state = _LANDED_NAMES.get(msg.landed_state, str(msg.landed_state))

    def _mission_current(self, msg: Any, _rx: float) -> None:
        self.mission_seq = msg.seq
        if msg.total != 0xFFFF:
            self.mission_total = msg.total
        if msg.mission_state:
            self.mission_state = msg.mission_state

    def _mission_item_reached(self, msg: Any, _rx: float) -> None:
        self.mission_reached_seq = msg.seq

    def _statustext(self, msg: Any, rx_time_s: float) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        text = text.rstrip("\x00")
        chunk_id = getattr(msg, "id", 0)
        last = self.last_statustext
        if chunk_id and last is not None and self._statustext_id == chunk_id:
            last.text += text  # a long text in 50-character chunks sharing one id
            return
        self._statustext_id = chunk_id
        entry = StatusText(rx_time_s, msg.severity, text)
        self.last_statustext = entry
        self.statustexts.append(entry)

    def _gps_global_origin(self, msg: Any, _rx: float) -> None:
        self.origin = GeodeticOrigin(
            mu.deg_from_dege7(msg.latitude),
            mu.deg_from_dege7(msg.longitude),
            mu.m_from_mm(msg.altitude),
        )

    def _home_position(self, msg: Any, _rx: float) -> None:
        self.home_ned_m = (msg.x, msg.y, msg.z)

    def _position_target(self, msg: Any, _rx: float) -> None:
        self.setpoint_pos_ned_m = (msg.x, msg.y, msg.z)

    def _time_usec(self, msg: Any, _rx: float) -> None:
        if 0 < msg.time_usec < _MAX_BOOT_TIME_US:
            self.vehicle_time_s = mu.s_from_us(msg.time_usec)

    def _hil_state(self, msg: Any, rx: float) -> None:
        self._time_usec(msg, rx)
        if self.origin is not None:
            n, e, d = self.origin.to_ned(
                mu.deg_from_dege7(msg.lat), mu.deg_from_dege7(msg.lon), mu.m_from_mm(msg.alt)
            )
            self.truth_pos_ned_m = (float(n), float(e), float(d))


_HANDLERS = {
    "HEARTBEAT": VehicleState._heartbeat,
    "LOCAL_POSITION_NED": VehicleState._local_position,
    "GLOBAL_POSITION_INT": VehicleState._global_position,
    "ATTITUDE": VehicleState._attitude,
    "ATTITUDE_QUATERNION": VehicleState._attitude_quaternion,
    "SYS_STATUS": VehicleState._sys_status,
    "BATTERY_STATUS": VehicleState._battery_status,
    "ESTIMATOR_STATUS": VehicleState._estimator_status,
    "EXTENDED_SYS_STATE": VehicleState._extended_sys_state,
    "MISSION_CURRENT": VehicleState._mission_current,
    "MISSION_ITEM_REACHED": VehicleState._mission_item_reached,
    "STATUSTEXT": VehicleState._statustext,
    "GPS_GLOBAL_ORIGIN": VehicleState._gps_global_origin,
    "HOME_POSITION": VehicleState._home_position,
    "POSITION_TARGET_LOCAL_NED": VehicleState._position_target,
    "ODOMETRY": VehicleState._time_usec,
    "HIL_STATE_QUATERNION": VehicleState._hil_state,
}
