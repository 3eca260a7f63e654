"""A scripted MAVLink vehicle: a stand-in that answers as docs/mavlink_contract.md says, for
testing and benchmarking the GCS over real loopback UDP before (and besides) the real autopilot.

It is deliberately simple — no flight dynamics: commands change its mode and armed flags, missions
and parameters are stored, telemetry is a smooth made-up circle. Faults can be scripted: drop the
first k answers to a command (to exercise retries), stay silent to a command (timeouts), refuse
parameter values out of a range, skip answering mission requests.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import dialect
from dialect import mavlink
from gcs.links import pack_message

COAXIAL = mavlink.MAV_TYPE_COAXIAL


@dataclass
class PeerScript:
    """What the peer does. command_results: MAV_CMD -> MAV_RESULT (default ACCEPTED).
    drop_first: MAV_CMD -> how many of its first COMMAND_LONGs to ignore. silent: commands never
    answered. param_limits: name -> (min, max); out-of-range sets are refused by echoing the old
    value. drop_mission_items: how many MISSION_ITEM_INT to ignore (the first ones)."""

    command_results: dict[int, int] = field(default_factory=dict)
    drop_first: dict[int, int] = field(default_factory=dict)
    silent: set[int] = field(default_factory=set)
    params: dict[str, float] = field(
        default_factory=lambda: {
            "MPC_XY_VEL_MAX": 2.0,
            "MPC_Z_VEL_MAX_UP": 1.0,
            "COM_OF_LOSS_T": 1.0,
        }
    )
    param_limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    drop_mission_items: int = 0
    announce_origin: bool = True  # False: GPS_GLOBAL_ORIGIN only on request
    telemetry_hz: float = 20.0
    heartbeat_hz: float = 1.0


def telemetry_messages(
    mav: Any,
    t_s: float,
    sysid: int,
    tick: int,
    target_ned_m: tuple[float, float, float] | None = None,
    target_vel_ned_mps: tuple[float, float, float] | None = None,
) -> list[Any]:
    """A realistic telemetry set (not packed) for one tick of a vehicle circling 1.5 m up.

    t_s: vehicle time since boot, seconds. tick: the tick counter; the fast set (attitude,
    position, setpoint echo, outputs) goes every tick, the slow set (SYS_STATUS,
    GLOBAL_POSITION_INT, EXTENDED_SYS_STATE, ESTIMATOR_STATUS, ODOMETRY) every 10th, as a
    vehicle's stream rates differ."""
    boot_ms = int(t_s * 1000)
    phase = 0.5 * t_s + sysid
    north, east, down = 3.0 * math.cos(phase), 3.0 * math.sin(phase), -1.5
    vn, ve = -1.5 * math.sin(phase), 1.5 * math.cos(phase)
    yaw = math.atan2(ve, vn)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    tn, te, td = target_ned_m if target_ned_m is not None else (north, east, down)
    tvn, tve, tvd = target_vel_ned_mps if target_vel_ned_mps is not None else (0.0, 0.0, 0.0)
    msgs = [
        mav.attitude_encode(boot_ms, 0.02, -0.01, yaw, 0.0, 0.0, 0.5),
        mav.attitude_quaternion_encode(boot_ms, cy, 0.0, 0.0, sy, 0.0, 0.0, 0.5, [0, 0, 0, 0]),
        mav.local_position_ned_encode(boot_ms, north, east, down, vn, ve, 0.0),
        mav.position_target_local_ned_encode(
            boot_ms,
            mavlink.MAV_FRAME_LOCAL_NED,
            0b110111000000,
            tn,
            te,
            td,
            tvn,
            tve,
            tvd,
            0,
            0,
            0,
            0,
            0,
        ),
        mav.servo_output_raw_encode(boot_ms * 1000, 0, 1600, 1620, 1500, 1500, 0, 0, 0, 0),
    ]
    if tick % 10 == 0:
        lat = 473977420 + int(north / 0.0111)  # ~1.11 cm per 1e-7 deg of latitude
        lon = 85455940 + int(east / 0.0075)
        sensors = 0x3FFFFFFF
        cov = [math.nan] * 21
        cov[0] = cov[6] = cov[11] = 1e-4
        msgs += [
            mav.sys_status_encode(sensors, sensors, sensors, 300, 11800, 350, 87, 0, 0, 0, 0, 0, 0),
            mav.global_position_int_encode(
                boot_ms, lat, lon, 489500, 1500, int(vn * 100), int(ve * 100), 0, 0
            ),
            mav.extended_sys_state_encode(0, mavlink.MAV_LANDED_STATE_IN_AIR),
            mav.estimator_status_encode(
                boot_ms * 1000, 0b111111111, 0.1, 0.2, 0.2, 0.1, 0.0, 0.0, 0.01, 0.01
            ),
            mav.odometry_encode(
                boot_ms * 1000,
                mavlink.MAV_FRAME_LOCAL_NED,
                mavlink.MAV_FRAME_BODY_FRD,
                north,
                east,
                down,
                [cy, 0.0, 0.0, sy],
                vn,
                ve,
                0.0,
                0.0,
                0.0,
                0.5,
                cov,
                [math.nan] * 21,
            ),
        ]
    return msgs


class ScriptedPeer:
    """One fake vehicle on its own UDP port, sending to the GCS address.

    received: list of (monotonic_s, msg) of everything the GCS sent it (for assertions)."""

    def __init__(
        self,
        sysid: int,
        gcs_address: tuple[str, int],
        script: PeerScript | None = None,
        origin_dege7: tuple[int, int, int] | None = (473977420, 85455940, 488000),
    ) -> None:
        self.sysid = sysid
        self.gcs_address = gcs_address
        self.script = script or PeerScript()
        self.origin_dege7 = origin_dege7
        self.mav = dialect.codec(sysid, 1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.address = self.sock.getsockname()
        self.armed = False
        self.custom_mode = 3 << 24 | 4 << 16  # AUTO.LOITER (HOLD)
        self.mission: list[Any] = []
        self.received: list[tuple[float, Any]] = []
        self.command_counts: dict[int, int] = {}
        self._upload: dict[str, Any] | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"peer-{sysid}", daemon=True)
        self._t0 = time.monotonic()
        self._mission_drops_left = self.script.drop_mission_items
        self.target_ned_m: tuple[float, float, float] | None = None
        self.target_vel_ned_mps: tuple[float, float, float] | None = None
        self._tick = 0

    # ---- lifecycle -----------------------------------------------------------------------------
    def start(self) -> ScriptedPeer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()

    def __enter__(self) -> ScriptedPeer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def messages(self, mtype: str) -> list[tuple[float, Any]]:
        with self._lock:
            return [(t, m) for t, m in self.received if m.get_type() == mtype]

    # ---- wire ----------------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        self.sock.sendto(pack_message(self.mav, msg), self.gcs_address)

    def _heartbeat(self) -> Any:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(
            COAXIAL, mavlink.MAV_AUTOPILOT_GENERIC, base, self.custom_mode, status
        )

    def _run(self) -> None:
        next_hb = next_tel = time.monotonic()
        origin_sent = not self.script.announce_origin
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self.send(self._heartbeat())
                if self.origin_dege7 and not origin_sent:
                    self.send(self.mav.gps_global_origin_encode(*self.origin_dege7))
                    origin_sent = True
                next_hb += 1.0 / self.script.heartbeat_hz
            if self.script.telemetry_hz > 0 and now >= next_tel:
                for m in telemetry_messages(
                    self.mav,
                    now - self._t0,
                    self.sysid,
                    self._tick,
                    self.target_ned_m,
                    self.target_vel_ned_mps,
                ):
                    self.send(m)
                self._tick += 1
                next_tel += 1.0 / self.script.telemetry_hz
            try:
                data, _ = self.sock.recvfrom(65535)
            except (TimeoutError, ConnectionRefusedError):
                continue
            except OSError:
                return
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    continue
                with self._lock:
                    self.received.append((time.monotonic(), msg))
                self._handle(msg)

    # ---- behaviour -----------------------------------------------------------------------------
    def _addressed(self, msg: Any) -> bool:
        return getattr(msg, "target_system", self.sysid) in (0, self.sysid)

    def _handle(self, msg: Any) -> None:
        if not self._addressed(msg):
            return
        handler: Callable[[Any], None] | None = getattr(self, "_on_" + msg.get_type().lower(), None)
        if handler is not None:
            handler(msg)

    def _ack(self, msg: Any, result: int) -> None:
        self.send(
            self.mav.command_ack_encode(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _on_command_long(self, msg: Any) -> None:
        self._on_command(msg, [msg.param1, msg.param2, msg.param3, msg.param4])

    def _on_command_int(self, msg: Any) -> None:
        self._on_command(msg, [msg.param1, msg.param2, msg.param3, msg.param4])

    def _on_command(self, msg: Any, p: list[float]) -> None:
        cmd = msg.command
        n = self.command_counts.get(cmd, 0) + 1
        self.command_counts[cmd] = n
        if cmd in self.script.silent or n <= self.script.drop_first.get(cmd, 0):
            return
        result = self.script.command_results.get(cmd, mavlink.MAV_RESULT_ACCEPTED)
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(p[0])
            if wanted != mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN or not self.origin_dege7:
                result = mavlink.MAV_RESULT_UNSUPPORTED
            self._ack(msg, result)
            if result == mavlink.MAV_RESULT_ACCEPTED and self.origin_dege7:
                self.send(self.mav.gps_global_origin_encode(*self.origin_dege7))
            return
        if result == mavlink.MAV_RESULT_ACCEPTED:
            if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = p[0] == 1
            elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
                main, sub = int(p[1]), int(p[2])
                self.custom_mode = int(p[1]) if p[1] >= 65536 else (main << 16 | sub << 24)
        self._ack(msg, result)
        self.send(self._heartbeat())  # report the change at once, as a vehicle should

    def _on_set_position_target_local_ned(self, msg: Any) -> None:
        # Echo what it follows from now on, as a vehicle does (no flight dynamics here).
        if msg.type_mask & 0b111 == 0:
            self.target_ned_m = (msg.x, msg.y, msg.z)
        if msg.type_mask & 0b111000 == 0:
            self.target_vel_ned_mps = (msg.vx, msg.vy, msg.vz)

    def _param_value(self, name: str) -> Any:
        names = list(self.script.params)
        return self.mav.param_value_encode(
            name.encode(),
            self.script.params[name],
            mavlink.MAV_PARAM_TYPE_REAL32,
            len(names),
            names.index(name),
        )

    def _on_param_request_list(self, _msg: Any) -> None:
        for name in self.script.params:
            self.send(self._param_value(name))

    def _on_param_request_read(self, msg: Any) -> None:
        names = list(self.script.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self.send(self._param_value(names[msg.param_index]))
        elif msg.param_id in self.script.params:
            self.send(self._param_value(msg.param_id))

    def _on_param_set(self, msg: Any) -> None:
        name = msg.param_id
        if name not in self.script.params:
            return
        lo, hi = self.script.param_limits.get(name, (-math.inf, math.inf))
        if lo <= msg.param_value <= hi:
            self.script.params[name] = msg.param_value
        else:
            self.send(
                self.mav.statustext_encode(
                    mavlink.MAV_SEVERITY_WARNING, f"{name} out of range".encode()
                )
            )
        self.send(self._param_value(name))

    def _on_mission_count(self, msg: Any) -> None:
        self._upload = {
            "count": msg.count,
            "items": {},
            "gcs": (msg.get_srcSystem(), msg.get_srcComponent()),
        }
        if msg.count == 0:
            self.mission = []
            self._upload = None
            self.send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0))
            return
        self._request_item(0)

    def _request_item(self, seq: int) -> None:
        assert self._upload is not None
        sys_, comp = self._upload["gcs"]
        self.send(self.mav.mission_request_int_encode(sys_, comp, seq))

    def _on_mission_item_int(self, msg: Any) -> None:
        up = self._upload
        if up is None:
            return
        if self._mission_drops_left > 0:
            self._mission_drops_left -= 1
            return  # pretend it was lost: the GCS must resend it when we ask again (or time out)
        up["items"][msg.seq] = msg
        nxt = msg.seq + 1
        if nxt < up["count"]:
            self._request_item(nxt)
        else:
            self.mission = [up["items"][i] for i in range(up["count"])]
            self._upload = None
            self.send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0))

    def _on_mission_request_list(self, msg: Any) -> None:
        self.send(
            self.mav.mission_count_encode(
                msg.get_srcSystem(), msg.get_srcComponent(), len(self.mission)
            )
        )

    def _on_mission_request_int(self, msg: Any) -> None:
        if msg.seq < len(self.mission):
            it = self.mission[msg.seq]
            self.send(
                self.mav.mission_item_int_encode(
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                    it.seq,
                    it.frame,
                    it.command,
                    it.current,
                    it.autocontinue,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    it.x,
                    it.y,
                    it.z,
                )
            )

    def _on_mission_clear_all(self, msg: Any) -> None:
        self.mission = []
        self.send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0))
