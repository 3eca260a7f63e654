"""MAVLink telemetry -> rerun: the one message-to-recording function shared by the live logger and
the tlog converter, so a converted tlog and the live recording hold the same content.

Entity layout (arena NED, metres, radians; viewed RIGHT_HAND_Z_DOWN):

    world                         view coordinates (static)
    world/arena                   12 m x 6 m cylinder outline (static)
    world/vehicle/<id>            Transform3D: LOCAL_POSITION_NED + ATTITUDE_QUATERNION
    world/vehicle/<id>/body       box the size of the airframe (static)
    world/trail/<id>              LineStrips3D of recent positions
    world/setpoint/<id>           Points3D from POSITION_TARGET_LOCAL_NED
    world/mission/<id>/points     Points3D of the mission's positions (MISSION_ITEM_INT)
    world/mission/<id>/path       LineStrips3D joining them
    world/uncertainty/<id>        Ellipsoids3D, 1-sigma position (ODOMETRY / ESTIMATOR_STATUS)
    world/truth/<id>              Points3D from HIL_STATE_QUATERNION (SITL ground truth)
    plots/<id>/attitude           Scalars roll, pitch, yaw (rad)
    plots/<id>/velocity           Scalars vn, ve, vd (m/s)
    plots/<id>/battery            Scalars voltage (V), remaining (0..1)
    plots/<id>/rotors             Scalars actuator outputs (SERVO_OUTPUT_RAW us, or -1..1)
    plots/<id>/estimator          Scalars innovation test ratios
    events/<id>/statustext        TextLog: STATUSTEXT at its severity
    events/<id>/mode              TextLog: mode changes (from HEARTBEAT)
    events/<id>/arming            TextLog: armed / disarmed
    events/<id>/gcs               TextLog: the logger's own remarks (e.g. a mission it cannot draw)

Timeline "sim_time": the vehicle's own clock (time_boot_ms / time_usec since boot), which is sim
time in SITL. Messages without a time stamp use the sending vehicle's latest time.

The high-rate series (pose, setpoint, plots) are buffered per entity and sent as columns
(`send_columns`) every 256 samples or 5 s of sim time, whichever first, and on `flush()` (the live
logger flushes every second of wall time, so a killed GCS still loses at most that): one
`rr.log` per sample costs ~50 us, which 50 vehicles' telemetry cannot afford. The buffering
depends only on the messages, so live and converted recordings hold the same data.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from gcs import mavlink_units as mu
from gcs.files.mission_item import GLOBAL_FRAMES
from gcs.identity import GCS_SYSTEM_ID
from gcs.modes import mode_name_from_custom_mode

TIMELINE = "sim_time"
ARENA_RADIUS_M = 6.0
ARENA_HEIGHT_M = 6.0
_BODY_HALF_SIZE_M = (0.17, 0.17, 0.12)  # 0.342 m rotor disc, ~0.24 m tall
_TRAIL_POINTS = 200  # sampled at 10 Hz: the last 20 s of flight
_TRAIL_SAMPLE_S = 0.1
_TRAIL_PERIOD_S = 0.5
_MAX_BOOT_TIME_US = 10**13
_SEVERITY_LEVEL = {
    0: rr.TextLogLevel.CRITICAL,
    1: rr.TextLogLevel.CRITICAL,
    2: rr.TextLogLevel.CRITICAL,
    3: rr.TextLogLevel.ERROR,
    4: rr.TextLogLevel.WARN,
    5: rr.TextLogLevel.INFO,
    6: rr.TextLogLevel.INFO,
    7: rr.TextLogLevel.DEBUG,
}
_ATTITUDE_NAMES = ["roll_rad", "pitch_rad", "yaw_rad"]
_VELOCITY_NAMES = ["vn_mps", "ve_mps", "vd_mps"]
_BATTERY_NAMES = ["voltage_v", "remaining_frac"]
_ESTIMATOR_NAMES = ["vel_ratio", "pos_horiz_ratio", "pos_vert_ratio", "mag_ratio", "hagl_ratio"]
_SERIES_NAMES = {
    "attitude": _ATTITUDE_NAMES,
    "velocity": _VELOCITY_NAMES,
    "battery": _BATTERY_NAMES,
    "estimator": _ESTIMATOR_NAMES,
}
_TIMED_US = (
    "ODOMETRY",
    "ESTIMATOR_STATUS",
    "HIL_STATE_QUATERNION",
    "SERVO_OUTPUT_RAW",
    "ACTUATOR_OUTPUT_STATUS",
)


_BATCH_ROWS = 256
_BATCH_SPAN_S = 5.0


class _ColumnBuffer:
    """Samples of one entity waiting to go out as one send_columns call."""

    def __init__(self, entity: str, kind: str) -> None:
        self.entity, self.kind = entity, kind
        self.times_s: list[float] = []
        self.rows: list[Any] = []

    def add(self, rec: rr.RecordingStream, t_s: float, row: Any) -> None:
        if self.rows and (
            len(self.rows) >= _BATCH_ROWS
            or t_s - self.times_s[0] >= _BATCH_SPAN_S
            or len(row) != len(self.rows[0])
        ):
            self.flush(rec)
        self.times_s.append(t_s)
        self.rows.append(row)

    def flush(self, rec: rr.RecordingStream) -> None:
        if not self.rows:
            return
        arr = np.asarray(self.rows, dtype=np.float64)
        if self.kind == "scalars":
            columns = rr.Scalars.columns(scalars=arr)
        elif self.kind == "pose":
            columns = rr.Transform3D.columns(translation=arr[:, :3], quaternion=arr[:, 3:])
        else:
            columns = rr.Points3D.columns(positions=arr)
        rec.send_columns(
            self.entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(self.times_s))],
            columns=columns,
        )
        self.times_s, self.rows = [], []


@dataclass
class _VehicleLog:
    time_s: float = 0.0
    pos: tuple[float, float, float] | None = None
    q_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    trail: deque[tuple[float, float, float]] = field(
        default_factory=lambda: deque(maxlen=_TRAIL_POINTS)
    )
    trail_logged_s: float = -math.inf
    trail_sampled_s: float = -math.inf
    mode: str | None = None
    armed: bool | None = None
    origin: GeodeticOrigin | None = None
    mission_count: int | None = None
    mission: dict[int, Any] = field(default_factory=dict)
    static_done: bool = False
    servo_channels: int = 0


def arena_outline() -> list[np.ndarray]:
    """Line strips (NED metres) outlining the arena cylinder: floor, ceiling and 8 uprights."""
    angles = np.linspace(0.0, 2.0 * np.pi, 73)
    ring = np.stack([ARENA_RADIUS_M * np.cos(angles), ARENA_RADIUS_M * np.sin(angles)], axis=1)
    floor = np.column_stack([ring, np.zeros(len(ring))])
    ceiling = np.column_stack([ring, np.full(len(ring), -ARENA_HEIGHT_M)])
    strips = [floor, ceiling]
    for a in np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False):
        x, y = ARENA_RADIUS_M * math.cos(a), ARENA_RADIUS_M * math.sin(a)
        strips.append(np.array([[x, y, 0.0], [x, y, -ARENA_HEIGHT_M]]))
    return strips


class RerunTelemetry:
    """Logs MAVLink messages into one rerun recording. Not thread-safe: one thread feeds it."""

    def __init__(self, rec: rr.RecordingStream, gcs_sysid: int = GCS_SYSTEM_ID) -> None:
        self.rec = rec
        self.gcs_sysid = gcs_sysid
        self._vehicles: dict[int, _VehicleLog] = {}
        self._time_set_s: float | None = None
        self._buffers: dict[str, _ColumnBuffer] = {}
        self.messages_logged = 0
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
        rec.log(
            "world/arena",
            rr.LineStrips3D(arena_outline(), colors=[(120, 120, 120)], radii=0.01),
            static=True,
        )

    def _buffered(self, entity: str, kind: str, t_s: float, row: Any) -> None:
        buf = self._buffers.get(entity)
        if buf is None:
            buf = self._buffers[entity] = _ColumnBuffer(entity, kind)
        buf.add(self.rec, t_s, row)

    def flush(self) -> None:
        """Send every buffered sample (call before closing, and periodically when live)."""
        for buf in self._buffers.values():
            buf.flush(self.rec)

    def _vehicle(self, sysid: int) -> _VehicleLog:
        v = self._vehicles.get(sysid)
        if v is None:
            v = self._vehicles[sysid] = _VehicleLog()
        if not v.static_done:
            v.static_done = True
            self.rec.log(
                f"world/vehicle/{sysid}/body",
                rr.Boxes3D(half_sizes=[_BODY_HALF_SIZE_M], labels=[f"{sysid}"]),
                static=True,
            )
            for group, names in _SERIES_NAMES.items():
                self.rec.log(f"plots/{sysid}/{group}", rr.SeriesLines(names=names), static=True)
            # Styles are static: per-message logs then carry only the data, which is what makes
            # thousands of messages a second affordable.
            self.rec.log(
                f"world/setpoint/{sysid}",
                rr.Points3D.from_fields(radii=[0.03], colors=[(255, 160, 0)]),
                static=True,
            )
            self.rec.log(
                f"world/truth/{sysid}",
                rr.Points3D.from_fields(radii=[0.02], colors=[(0, 200, 0)]),
                static=True,
            )
            self.rec.log(
                f"world/trail/{sysid}", rr.LineStrips3D.from_fields(radii=[0.005]), static=True
            )
            self.rec.log(
                f"world/uncertainty/{sysid}",
                rr.Ellipsoids3D.from_fields(colors=[(80, 160, 255, 80)]),
                static=True,
            )
        return v

    def log_message(self, msg: Any) -> None:
        """Log one MAVLink message (received from a vehicle or sent to one by a GCS)."""
        mtype = msg.get_type()
        handler = getattr(self, "_on_" + mtype.lower(), None)
        if handler is None:
            return
        src = msg.get_srcSystem()
        if src == self.gcs_sysid or msg.get_srcComponent() == mavlink.MAV_COMP_ID_MISSIONPLANNER:
            # From a ground station: only what it tells a vehicle (mission items) is of interest.
            if mtype not in ("MISSION_ITEM_INT", "MISSION_COUNT"):
                return
            sysid = msg.target_system
        else:
            sysid = src
            if mtype == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
                return
        v = self._vehicle(sysid)
        t_s = self._message_time_s(msg, mtype)
        if t_s is not None and src != self.gcs_sysid:
            v.time_s = t_s
        if v.time_s != self._time_set_s:
            self.rec.set_time(TIMELINE, duration=v.time_s)
            self._time_set_s = v.time_s
        handler(sysid, v, msg)
        self.messages_logged += 1

    @staticmethod
    def _message_time_s(msg: Any, mtype: str) -> float | None:
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            return mu.s_from_ms(boot_ms)
        if mtype in _TIMED_US and 0 < msg.time_usec < _MAX_BOOT_TIME_US:
            return mu.s_from_us(msg.time_usec)
        return None

    # ---- pose ----------------------------------------------------------------------------------
    def _log_pose(self, sysid: int, v: _VehicleLog) -> None:
        if v.pos is None:
            return
        self._buffered(f"world/vehicle/{sysid}", "pose", v.time_s, (*v.pos, *v.q_xyzw))

    def _on_local_position_ned(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        v.pos = (msg.x, msg.y, msg.z)
        self._log_pose(sysid, v)
        self._buffered(f"plots/{sysid}/velocity", "scalars", v.time_s, (msg.vx, msg.vy, msg.vz))
        if v.time_s - v.trail_sampled_s >= _TRAIL_SAMPLE_S:
            v.trail_sampled_s = v.time_s
            v.trail.append(v.pos)
        if v.time_s - v.trail_logged_s >= _TRAIL_PERIOD_S:
            v.trail_logged_s = v.time_s
            self.rec.log(
                f"world/trail/{sysid}", rr.LineStrips3D.from_fields(strips=[list(v.trail)])
            )

    def _on_attitude_quaternion(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        # Kept for the next LOCAL_POSITION_NED: one pose per position sample (they stream at
        # the same rate), not two half-updated ones.
        v.q_xyzw = (msg.q2, msg.q3, msg.q4, msg.q1)

    def _on_attitude(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        row = (msg.roll, msg.pitch, msg.yaw)
        self._buffered(f"plots/{sysid}/attitude", "scalars", v.time_s, row)

    def _on_position_target_local_ned(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        if msg.type_mask & 0b111 == 0b111:
            return  # no position in this setpoint (a velocity setpoint)
        self._buffered(f"world/setpoint/{sysid}", "points", v.time_s, (msg.x, msg.y, msg.z))

    def _on_hil_state_quaternion(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        if v.origin is None:
            return
        ned = v.origin.to_ned(
            mu.deg_from_dege7(msg.lat), mu.deg_from_dege7(msg.lon), mu.m_from_mm(msg.alt)
        )
        self.rec.log(f"world/truth/{sysid}", rr.Points3D.from_fields(positions=[ned]))

    # ---- estimator -----------------------------------------------------------------------------
    def _on_odometry(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        cov = msg.pose_covariance
        if math.isnan(cov[0]):
            return
        # Upper-triangle row-major 6x6: x, y, z variances sit at 0, 6 and 11.
        sigma = [math.sqrt(max(cov[i], 0.0)) for i in (0, 6, 11)]
        self._log_uncertainty(sysid, (msg.x, msg.y, msg.z), sigma)

    def _on_estimator_status(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        row = (msg.vel_ratio, msg.pos_horiz_ratio, msg.pos_vert_ratio, msg.mag_ratio)
        self._buffered(f"plots/{sysid}/estimator", "scalars", v.time_s, (*row, msg.hagl_ratio))
        if v.pos is not None and msg.pos_horiz_accuracy > 0:
            h, vert = msg.pos_horiz_accuracy, msg.pos_vert_accuracy
            self._log_uncertainty(sysid, v.pos, [h, h, vert])

    def _log_uncertainty(self, sysid: int, center: Any, sigma_m: list[float]) -> None:
        self.rec.log(
            f"world/uncertainty/{sysid}",
            rr.Ellipsoids3D.from_fields(centers=[center], half_sizes=[sigma_m]),
        )

    # ---- outputs, power ------------------------------------------------------------------------
    def _on_servo_output_raw(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        raw = (
            msg.servo1_raw,
            msg.servo2_raw,
            msg.servo3_raw,
            msg.servo4_raw,
            msg.servo5_raw,
            msg.servo6_raw,
            msg.servo7_raw,
            msg.servo8_raw,
        )
        used = tuple(float(x) for x in raw if x != 0)
        if used:
            self._buffered(f"plots/{sysid}/rotors", "scalars", v.time_s, used)

    def _on_actuator_output_status(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        n = min(msg.active, len(msg.actuator))
        if n:
            self._buffered(f"plots/{sysid}/rotors", "scalars", v.time_s, tuple(msg.actuator[:n]))

    def _on_sys_status(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        if msg.voltage_battery == 0xFFFF:
            return
        remaining = msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 else math.nan
        row = (mu.volt_from_mv(msg.voltage_battery), remaining)
        self._buffered(f"plots/{sysid}/battery", "scalars", v.time_s, row)

    # ---- events --------------------------------------------------------------------------------
    def _event(self, sysid: int, kind: str, text: str, level: Any) -> None:
        # One entity per kind: events of different kinds often share a sim time.
        self.rec.log(f"events/{sysid}/{kind}", rr.TextLog(text, level=level))

    def _on_statustext(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        self._event(
            sysid, "statustext", text.rstrip("\x00"), _SEVERITY_LEVEL.get(msg.severity, "INFO")
        )

    def _on_heartbeat(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        mode = mode_name_from_custom_mode(msg.custom_mode)
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if mode != v.mode:
            self._event(sysid, "mode", f"mode {v.mode or '-'} -> {mode}", rr.TextLogLevel.INFO)
            v.mode = mode
        if armed != v.armed:
            if v.armed is not None or armed:
                self._event(sysid, "arming", "armed" if armed else "disarmed", rr.TextLogLevel.INFO)
            v.armed = armed

    def _on_gps_global_origin(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        v.origin = GeodeticOrigin(
            mu.deg_from_dege7(msg.latitude),
            mu.deg_from_dege7(msg.longitude),
            mu.m_from_mm(msg.altitude),
        )

    # ---- mission -------------------------------------------------------------------------------
    def _on_mission_count(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        if msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            v.mission_count = msg.count
            v.mission = {}

    def _on_mission_item_int(self, sysid: int, v: _VehicleLog, msg: Any) -> None:
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION or v.mission_count is None:
            return
        v.mission[msg.seq] = msg
        if len(v.mission) == v.mission_count and msg.seq == v.mission_count - 1:
            self._log_mission(sysid, v)

    def _log_mission(self, sysid: int, v: _VehicleLog) -> None:
        points = []
        for seq in range(v.mission_count or 0):
            it = v.mission[seq]
            if it.frame == mavlink.MAV_FRAME_LOCAL_NED:
                points.append((mu.m_from_local_int(it.x), mu.m_from_local_int(it.y), it.z))
            elif it.frame in GLOBAL_FRAMES and v.origin is not None and (it.x or it.y):
                relative = it.frame in (
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                )
                down = -it.z if relative else v.origin.alt_m - it.z
                n, e, _ = v.origin.to_ned(
                    mu.deg_from_dege7(it.x), mu.deg_from_dege7(it.y), v.origin.alt_m - down
                )
                points.append((float(n), float(e), down))
        if not points:
            self._event(sysid, "gcs", "mission has no positions to draw (no origin?)", "WARN")
            return
        self.rec.log(
            f"world/mission/{sysid}/points",
            rr.Points3D(points, radii=0.04, labels=[str(i) for i in range(len(points))]),
        )
        self.rec.log(f"world/mission/{sysid}/path", rr.LineStrips3D([points], radii=0.005))
