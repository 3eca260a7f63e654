"""The vehicle's MAVLink endpoint: parse what peers send, answer them, stream telemetry.

No sockets and no clock: `receive(data, peer, t_us)` takes the bytes of one datagram (or serial
read) from a peer, `publish(view, events, reached)` runs once per vehicle step with the vehicle
clock, and `take_outgoing()` hands over [(peer or None, bytes)] for the shell to send (None:
every link). What is said and answered follows docs/mavlink_contract.md; signing is
the system's (signing.py): once a key is set, everything sent is signed and unsigned commands
are refused.

It keeps link state (peers, signing, streams, the mission transfer) and no flight state: every
flight input goes to the commander as a typed value (autopilot/commander_api.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable

import numpy as np

import dialect
from autopilot.commander_api import (
    ACCEPTED,
    RESULT_DENIED,
    RESULT_TEMPORARILY_REJECTED,
    CommanderApi,
    CommanderStatus,
    CommandResult,
    Event,
    ManualInput,
    Severity,
)
from autopilot.mavlink import commands, offboard, telemetry, units
from autopilot.mavlink.flock_params import apply_flock_params, flock_params_message
from autopilot.mavlink.links import Link, pack_next
from autopilot.mavlink.mission_protocol import MissionProtocol
from autopilot.mavlink.mocap import MOCAP_RELAY_SYSID, MocapError, PoseFix, pose_from_message
from autopilot.mavlink.neighbors import neighbor_frame
from autopilot.mavlink.params_protocol import ParamProtocol
from autopilot.mavlink.signing import SigningError, SigningKey, SystemSigning
from autopilot.mavlink.streams import StreamError, StreamScheduler
from autopilot.params import ParamError, ParamRegistry
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from flightcore.modes import FlightMode

VERSION = (0, 1, 0)
FIRMWARE_TYPE_OFFICIAL = 255
# Identities we must never use (MAVSDK ignores QGC's 255/190) and never mistake for a GCS.
FORBIDDEN_IDENTITY = (255, 190)
STATUSTEXT_LEN = 50
MANUAL_AXIS_INVALID = 32767  # MANUAL_CONTROL: INT16_MAX marks an axis as not given
FTP_OP_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7
MAX_PENDING_POSES = 64

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
)

# Messages that carry target_system/target_component and are for the addressed system only.
_TARGETED = frozenset(
    {
        "COMMAND_LONG",
        "COMMAND_INT",
        "SET_MODE",
        "PARAM_REQUEST_LIST",
        "PARAM_REQUEST_READ",
        "PARAM_SET",
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST_LIST",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
        "MISSION_ACK",
        "SET_POSITION_TARGET_LOCAL_NED",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "SET_GPS_GLOBAL_ORIGIN",
        "REQUEST_DATA_STREAM",
        "SETUP_SIGNING",
        "FILE_TRANSFER_PROTOCOL",
        "US_FLOCK_PARAMS",
    }
)
_MISSION = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST_LIST",
        "MISSION_CLEAR_ALL",
        "MISSION_ACK",
    }
)


def flight_sw_version() -> int:
    major, minor, patch = VERSION
    return major << 24 | minor << 16 | patch << 8 | FIRMWARE_TYPE_OFFICIAL


class MavlinkEndpoint:
    """One vehicle's MAVLink side. sysid 1..250, compid 1 (the autopilot)."""

    def __init__(
        self,
        sysid: int,
        params: ParamRegistry,
        commander: CommanderApi,
        origin: GeodeticOrigin,
        *,
        compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
        on_params_changed: Callable[[str, float], None] | None = None,
        takeoff_param: str = "MIS_TAKEOFF_ALT",
        cruise_param: str = "MPC_XY_CRUISE",
        signing_key: SigningKey | None = None,
        signing_floor_10us: int = 0,
        on_signing_changed: Callable[[SigningKey | None], None] | None = None,
    ) -> None:
        if not 1 <= sysid <= 250:
            raise ValueError(f"system id {sysid} outside 1..250")
        if (sysid, compid) == FORBIDDEN_IDENTITY:
            raise ValueError("255/190 is QGroundControl's identity")
        self.sysid, self.compid = sysid, compid
        self.commander = commander
        self.origin = origin
        self.params = params
        self._takeoff_param = takeoff_param
        self._cruise_param = cruise_param
        self._on_params_changed = on_params_changed or (lambda _n, _v: None)
        self._links: dict[Hashable, Link] = {}
        self.signing = SystemSigning(signing_key, signing_floor_10us)
        self._on_signing_changed = on_signing_changed or (lambda _k: None)
        self._broadcast = dialect.codec(sysid, compid)
        self.signing.attach(self._broadcast)
        self._out: list[tuple[Hashable | None, bytes]] = []
        self.streams = StreamScheduler()
        self._t_us = 0
        self._view: telemetry.TelemetryView | None = None
        self._last_mode: FlightMode | None = None
        self._last_armed = False
        self._last_home: np.ndarray | None = None
        self._intended_custom_mode = 0
        self._pending_poses: list[PoseFix] = []  # for the estimator, taken every step
        self.rejected_poses = 0
        self.telemetry_skipped = 0  # periodic reports that could not be built (non-finite state)
        self._statustext_id = 0  # id of the last chunked STATUSTEXT (1..65535)
        # Per sender, the last command carried out and its answer: see _command.
        self._carried_out: dict[tuple[int, int], tuple[commands.Command, CommandResult]] = {}
        self.params_proto = ParamProtocol(
            params, self._param_changed, self._refuse, can_set=lambda _n: ""
        )
        self.mission = MissionProtocol(
            self._broadcast,
            self.send,
            self.commander.set_mission,
            lambda: (self.origin, self._status().home_ned_m, self.home_alt_m()),
            self._refuse,
        )

    # ------------------------------------------------------------------ plumbing
    def link(self, peer: Hashable, trusted: bool = False) -> Link:
        link = self._links.get(peer)
        if link is None:
            link = self._links[peer] = Link(peer, self.sysid, self.compid, trusted, self.signing)
        elif trusted:
            link.trusted = True
        return link

    def telemetry_peers(self) -> frozenset[Hashable]:
        """Peers that get broadcast telemetry: every one that spoke as something other than the
        tracking relay (the relay only feeds us; flooding it would be waste)."""
        return frozenset(p for p, link in self._links.items() if link.sysids - {MOCAP_RELAY_SYSID})

    def send(self, msg: mavlink.MAVLink_message, peer: Hashable | None = None) -> None:
        """Queue msg for one peer, or (None) for every link. Replies and broadcasts share one
        codec, so a GCS sees one gap-free sequence (MAVProxy and QGC count gaps as link loss);
        with signing on, every packet is signed."""
        self.signing.advance(self._t_us)
        self._out.append((peer, pack_next(self._broadcast, msg)))

    def take_outgoing(self) -> list[tuple[Hashable | None, bytes]]:
        out, self._out = self._out, []
        return out

    def take_pose_fixes(self) -> list[PoseFix]:
        out, self._pending_poses = self._pending_poses, []
        return out

    def statustext(self, severity: int, text: str, peer: Hashable | None = None) -> None:
        """STATUSTEXT, split into 50-character chunks (with an id) when longer."""
        data = text.encode("ascii", errors="replace")
        chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, max(len(data), 1), STATUSTEXT_LEN)]
        msg_id = 0
        if len(chunks) > 1:
            self._statustext_id = self._statustext_id % 65535 + 1
            msg_id = self._statustext_id
        for n, chunk in enumerate(chunks):
            self.send(self._broadcast.statustext_encode(severity, chunk, msg_id, n), peer)

    def _refuse(self, text: str) -> None:
        self.statustext(Severity.WARNING, text)

    def _param_changed(self, name: str, value: float) -> None:
        self._on_params_changed(name, value)

    # ------------------------------------------------------------------ context for commands
    def now_us(self) -> int:
        return self._t_us

    def _status(self) -> CommanderStatus:
        # Live, not the last step's: a command earlier in this datagram may have changed it.
        return self.commander.status()

    def position_ned_m(self) -> np.ndarray:
        if self._view is not None:
            return np.array(self._view.nav.pos_ned_m, dtype=float)
        return np.array(self._status().home_ned_m, dtype=float)

    def yaw_rad(self) -> float:
        return self._view.nav.yaw_rad if self._view is not None else 0.0

    def home_alt_m(self) -> float:
        return self.origin.to_geodetic(self._status().home_ned_m)[2]

    def note_intended_mode(self, mode: FlightMode) -> None:
        """The mode a user last asked for (CURRENT_MODE.intended_custom_mode): it differs from the
        mode flown when the commander refused it or a failsafe took over."""
        self._intended_custom_mode = mode.custom_mode
        self.streams.trigger(mavlink.MAVLINK_MSG_ID_CURRENT_MODE, self._t_us)

    def default_speed_mps(self) -> float:
        """The cruise speed DO_CHANGE_SPEED -2 returns to: the parameter's default."""
        if self._cruise_param in self.params:
            return self.params.spec(self._cruise_param).default
        return math.nan

    def mission_seq_offset(self) -> int:
        return self.mission.seq_offset

    def landing_sequence_seq(self) -> int | None:
        """The commander's seq of the mission's first DO_LAND_START item, None without one."""
        for raw in self.mission.items:
            if raw.command == mavlink.MAV_CMD_DO_LAND_START:
                return raw.seq - self.mission.seq_offset
        return None

    def takeoff_default_alt_m(self) -> float:
        if self._takeoff_param in self.params:
            return self.params[self._takeoff_param]
        return math.nan

    def autopilot_version(self) -> mavlink.MAVLink_message:
        uid = 0x5553_0000_0000_0000 | self.sysid  # "US" + system id: stable per vehicle
        return self._broadcast.autopilot_version_encode(
            CAPABILITIES, flight_sw_version(), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid
        )

    def request_message(self, msg_id: int, param2: float, peer: Hashable) -> CommandResult:
        mav = self._broadcast
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.send(self.autopilot_version(), peer)
        elif msg_id == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            self.send(telemetry.gps_global_origin_of(mav, self.origin, self._t_us), peer)
        elif msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self.send(telemetry.heartbeat_of(mav, self._status()), peer)
        elif msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
            self.send(
                telemetry.mission_current_of(mav, self._status(), self.mission.seq_offset), peer
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES:
            index = int(param2) if math.isfinite(param2) else 0
            try:
                msgs = telemetry.available_modes(mav, index)
            except ValueError as exc:
                return commands.denied(str(exc))
            for m in msgs:
                self.send(m, peer)
        elif msg_id == getattr(mavlink, "MAVLINK_MSG_ID_CURRENT_MODE", None):
            m = telemetry.current_mode_of(mav, self._status(), self._intended_custom_mode)
            if m is not None:
                self.send(m, peer)
        elif msg_id in telemetry.BUILDERS:
            if self._view is None:
                return CommandResult(RESULT_TEMPORARILY_REJECTED, "")
            try:
                built = telemetry.BUILDERS[msg_id](mav, self._view)
            except ValueError:
                built = None
            if built is None:
                return CommandResult(RESULT_DENIED, "")  # e.g. no sonar echo, no setpoint
            self.send(built, peer)
        else:
            return CommandResult(RESULT_DENIED, "")
        return ACCEPTED

    def set_message_interval(self, msg_id: int, interval_us: float) -> CommandResult:
        try:
            self.streams.set_interval(msg_id, interval_us, self._t_us)
        except StreamError as exc:
            return commands.denied(str(exc))
        return ACCEPTED

    def send_message_interval(self, msg_id: int, peer: Hashable) -> CommandResult:
        if not 0 <= msg_id <= 0xFFFF:
            return commands.denied(f"message id {msg_id} refused")
        # 0 = "not available" in MESSAGE_INTERVAL for messages we never stream.
        interval = self.streams.interval_us(msg_id) if self.streams.streamable(msg_id) else 0
        self.send(self._broadcast.message_interval_encode(msg_id, interval), peer)
        return ACCEPTED

    # ------------------------------------------------------------------ receiving
    def _addressed(self, msg: mavlink.MAVLink_message) -> bool:
        sys_ = getattr(msg, "target_system", 0)
        comp = getattr(msg, "target_component", 0)
        return sys_ in (0, self.sysid) and comp in (0, self.compid)

    def receive(
        self, data: bytes, peer: Hashable, t_us: int | None = None, trusted: bool = False
    ) -> None:
        """Handle one datagram from peer. t_us: the vehicle clock now (default: the last step's)."""
        if t_us is not None:
            self._t_us = max(self._t_us, int(t_us))
        link = self.link(peer, trusted)
        msgs = link.parse(data)
        for refusal in link.refusals_to_tell(self._t_us):
            self.statustext(Severity.WARNING, refusal, peer)
        for msg in msgs:
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if src == (self.sysid, self.compid):
                continue  # our own packets echoed back by a router
            kind = msg.get_type()
            if kind in _TARGETED and not self._addressed(msg):
                continue
            try:
                self._dispatch(kind, msg, peer, link)
            except (ValueError, OverflowError) as exc:
                # A field our converters refused (NaN where an int goes, absurd values): the
                # sender hears why; nothing was changed because handlers validate first.
                self.statustext(Severity.WARNING, f"{kind} refused: {exc}"[:100], peer)

    def _dispatch(self, kind: str, msg, peer: Hashable, link: Link) -> None:
        t = self._t_us
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS and msg.get_srcSystem() != MOCAP_RELAY_SYSID:
                self.commander.gcs_heartbeat(t)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(kind, msg, peer)
        elif kind == "SET_MODE":
            if not msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = commands.denied("only custom modes can be set")
            else:
                try:
                    mode = FlightMode.from_custom_mode(msg.custom_mode)
                except ValueError as exc:
                    result = commands.denied(str(exc))
                else:
                    self.note_intended_mode(mode)
                    result = self.commander.set_mode(t, mode)
            self._ack(mavlink.MAVLINK_MSG_ID_SET_MODE, result, msg, peer)
        elif kind == "PARAM_REQUEST_LIST":
            for m in self.params_proto.all_values(self._broadcast):
                self.send(m, peer)
        elif kind == "PARAM_REQUEST_READ":
            m = self.params_proto.read(self._broadcast, msg)
            if m is not None:
                self.send(m, peer)
        elif kind == "PARAM_SET":
            m = self.params_proto.set(self._broadcast, msg)
            if m is not None:
                self.send(m)  # every GCS should see the new value
        elif kind in _MISSION:
            before = self.mission.items
            self.mission.handle(msg, peer, t)
            if self.mission.items is not before:
                # A new (or cleared) mission shows in MISSION_CURRENT at once.
                self.streams.trigger(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, t)
        elif kind == "MISSION_SET_CURRENT":
            result = self.commander.set_mission_current(t, int(msg.seq) - self.mission.seq_offset)
            if result.accepted:
                self.send(
                    telemetry.mission_current_of(
                        self._broadcast, self.commander.status(), self.mission.seq_offset
                    )
                )
            else:
                self._refuse(result.text or f"mission item {msg.seq} refused")
        elif kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
            self._setpoint(kind, msg, peer)
        elif kind in ("ATT_POS_MOCAP", "VISION_POSITION_ESTIMATE", "ODOMETRY"):
            try:
                fix = pose_from_message(msg, t)
            except MocapError:
                self.rejected_poses += 1  # at 100+ Hz a STATUSTEXT per bad pose would flood
                return
            if len(self._pending_poses) >= MAX_PENDING_POSES:
                self._pending_poses.pop(0)
            self._pending_poses.append(fix)
        elif kind == "SET_GPS_GLOBAL_ORIGIN":
            self._set_origin(msg, peer)
        elif kind == "US_NEIGHBOR_LIST":
            self.commander.neighbor_reports(neighbor_frame(msg, self.sysid))
        elif kind == "US_FLOCK_PARAMS":
            self._flock_params(msg, peer)
        elif kind == "MANUAL_CONTROL":
            if msg.target in (0, self.sysid):
                self.commander.manual_input(self._sticks(msg, t))
        elif kind == "PING":
            if msg.target_system == 0:
                self.send(
                    self._broadcast.ping_encode(
                        msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
                    ),
                    peer,
                )
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                self.send(self._broadcast.timesync_encode(t * 1000, msg.ts1), peer)
        elif kind == "REQUEST_DATA_STREAM":
            try:
                self.streams.set_group_rate(
                    msg.req_stream_id, float(msg.req_message_rate), bool(msg.start_stop), t
                )
            except StreamError as exc:
                self._refuse(str(exc))
        elif kind == "FILE_TRANSFER_PROTOCOL":
            self._ftp_nak(msg, peer)
        elif kind == "SETUP_SIGNING":
            try:
                self.signing.setup(
                    bytes(msg.secret_key),
                    msg.initial_timestamp,
                    t,
                    trusted=link.trusted,
                    armed=self._status().armed,
                )
            except SigningError as exc:
                self.statustext(Severity.WARNING, f"signing: {exc}", peer)
            else:
                self._on_signing_changed(self.signing.saved())
                state = "on" if self.signing.enabled else "off"
                self.statustext(Severity.INFO, f"signing {state} for system {self.sysid}")

    def _command(self, kind: str, msg, peer: Hashable) -> None:
        long = kind == "COMMAND_LONG"
        cmd = commands.Command.from_long(msg) if long else commands.Command.from_int(msg)
        try:
            result = commands.handle(self, cmd, peer)
        except (ValueError, OverflowError) as exc:
            # A parameter no conversion takes (inf where an index goes): never silence.
            result = commands.denied(f"bad parameter: {exc}")
        done = self._carried_out.get(cmd.source)
        if result.accepted:
            self._carried_out[cmd.source] = (cmd, result)
        elif long and msg.confirmation > 0 and done is not None and done[0].same_as(cmd):
            # A resend (confirmation > 0) of the command we just carried out, whose ACK was
            # lost: what its first copy did may refuse it now (a LAND after touchdown), so the
            # sender hears the first copy's answer. Refused, the resend changed nothing.
            result = done[1]
        else:
            self._carried_out.pop(cmd.source, None)  # a refused new command: nothing to resend
        self._ack(cmd.command, result, msg, peer)

    def _ack(self, command: int, result: CommandResult, msg, peer: Hashable) -> None:
        self.send(
            self._broadcast.command_ack_encode(
                command, result.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            ),
            peer,
        )
        if result.text and not result.accepted:
            self.statustext(Severity.WARNING, result.text, peer)

    def _flock_params(self, msg: mavlink.MAVLink_message, peer: Hashable) -> None:
        """Set the flock parameters (all or none) and answer every GCS with the values held."""
        try:
            changed = apply_flock_params(self.params, msg)
        except ParamError as exc:
            self.statustext(Severity.WARNING, f"US_FLOCK_PARAMS refused: {exc}", peer)
        else:
            for name, value in changed.items():
                self._param_changed(name, value)
        reply = flock_params_message(
            self._broadcast, self.params, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self.send(reply)

    def _sticks(self, msg, t: int) -> ManualInput:
        def axis(v: int, lo: float) -> float:
            # An axis the sender does not drive is centred (throttle: zero).
            return 0.0 if v == MANUAL_AXIS_INVALID else min(max(v / 1000.0, lo), 1.0)

        return ManualInput(
            t, axis(msg.x, -1.0), axis(msg.y, -1.0), axis(msg.z, 0.0), axis(msg.r, -1.0)
        )

    def _setpoint(self, kind: str, msg, peer: Hashable) -> None:
        try:
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                sp = offboard.local_setpoint(msg, self.position_ned_m(), self.yaw_rad())
            else:
                sp = offboard.global_setpoint(msg, self.origin, self.home_alt_m())
        except offboard.SetpointError as exc:
            self.statustext(Severity.WARNING, f"setpoint refused: {exc}", peer)
            return
        result = self.commander.offboard_setpoint(self._t_us, sp)
        if not result.accepted and result.text:
            self.statustext(Severity.WARNING, result.text, peer)

    def _set_origin(self, msg, peer: Hashable) -> None:
        if self._status().armed:
            self.statustext(Severity.WARNING, "origin not changed while armed", peer)
            return
        try:
            origin = GeodeticOrigin(
                units.deg_from_deg_e7(msg.latitude),
                units.deg_from_deg_e7(msg.longitude),
                units.m_from_mm(msg.altitude),
            )
        except ValueError as exc:
            self.statustext(Severity.WARNING, f"origin refused: {exc}", peer)
            return
        self.origin = origin
        self.send(telemetry.gps_global_origin_of(self._broadcast, origin, self._t_us))
        self.streams.trigger(mavlink.MAVLINK_MSG_ID_HOME_POSITION, self._t_us)

    def _ftp_nak(self, msg, peer: Hashable) -> None:
        req = bytes(msg.payload)
        seq = int.from_bytes(req[0:2], "little") if len(req) >= 2 else 0
        session = req[2] if len(req) > 2 else 0
        opcode = req[3] if len(req) > 3 else 0
        payload = bytearray(251)
        payload[0:2] = ((seq + 1) & 0xFFFF).to_bytes(2, "little")
        payload[2], payload[3], payload[4], payload[5] = session, FTP_OP_NAK, 1, opcode
        payload[12] = FTP_ERR_UNKNOWN_COMMAND
        self.send(
            self._broadcast.file_transfer_protocol_encode(
                0, msg.get_srcSystem(), msg.get_srcComponent(), list(payload)
            ),
            peer,
        )

    # ------------------------------------------------------------------ publishing
    def view_fields(self) -> dict[str, int]:
        """What the endpoint puts in a TelemetryView: the mission's seq offset and the mode last
        asked for."""
        return {
            "mission_seq_offset": self.mission.seq_offset,
            "intended_custom_mode": self._intended_custom_mode,
        }

    def publish(
        self, view: telemetry.TelemetryView, events: list[Event], reached: list[int]
    ) -> None:
        """Once per vehicle step: events, mission progress, on-change and periodic telemetry.
        The view carries this endpoint's view_fields() (the vehicle builds it once a step)."""
        self._t_us = max(self._t_us, view.t_us)
        t, st, mav = view.t_us, view.status, self._broadcast
        for ev in events:
            self.statustext(int(ev.severity), ev.text)
        self._view = view
        for seq in reached:
            self.send(mav.mission_item_reached_encode(seq + self.mission.seq_offset))
            self.streams.trigger(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, t)
        if st.mode is not self._last_mode or st.armed != self._last_armed:
            # A mode change or (dis)arming shows at once: MAVSDK waits for both in the heartbeat
            # (and fills DO_SET_MODE's base mode from the armed flag it last saw).
            self._last_mode, self._last_armed = st.mode, st.armed
            self.streams.trigger(mavlink.MAVLINK_MSG_ID_HEARTBEAT, t)
            self.streams.trigger(mavlink.MAVLINK_MSG_ID_CURRENT_MODE, t)
        home = np.asarray(st.home_ned_m, dtype=float)
        if self._last_home is None or not np.array_equal(home, self._last_home):
            self._last_home = home.copy()
            self.streams.trigger(mavlink.MAVLINK_MSG_ID_HOME_POSITION, t)
            self.streams.trigger(mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, t)
        self.mission.tick(t)
        for msg_id in self.streams.due(t):
            try:
                m = telemetry.BUILDERS[msg_id](mav, view)
            except ValueError:
                # A non-finite estimate cannot be put in integer fields: that report is skipped
                # (SYS_STATUS and ESTIMATOR_STATUS still say the estimate is bad); the loop goes on.
                self.telemetry_skipped += 1
                continue
            if m is not None:
                self.send(m)
