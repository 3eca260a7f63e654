"""The MAVLink mission protocol (MISSION type) on the vehicle clock, and mission items ->
commander_api.MissionItem in arena NED.

Upload: MISSION_COUNT -> MISSION_REQUEST_INT x N <- MISSION_ITEM_INT (or legacy MISSION_ITEM) ->
MISSION_ACK, with re-requests after a timeout and a cancel after the retries run out. The new
mission replaces the old one only when every item arrived, converted and was accepted by the
commander: a failed or partial upload leaves the previous mission intact. Download:
MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT / MISSION_REQUEST -> ITEM_INT / ITEM.
RALLY and FENCE are not implemented and are answered MAV_MISSION_UNSUPPORTED.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import numpy as np

from autopilot.commander_api import CommandResult, MissionItem
from autopilot.mavlink import units
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin

MAX_ITEMS = 500
ITEM_TIMEOUT_US = 1_500_000  # MAVLink's mission item timeout; generous for SITL speed-ups
MAX_RETRIES = 5

NAV_WITH_POSITION = (
    mavlink.MAV_CMD_NAV_WAYPOINT,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM,
    mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_TAKEOFF,
)
SUPPORTED_COMMANDS = (
    *NAV_WITH_POSITION,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_NAV_DELAY,
    mavlink.MAV_CMD_DO_CHANGE_SPEED,
    mavlink.MAV_CMD_DO_JUMP,
    mavlink.MAV_CMD_DO_LAND_START,
)
GLOBAL_FRAMES = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
SUPPORTED_FRAMES = (
    *GLOBAL_FRAMES,
    *RELATIVE_FRAMES,
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_MISSION,
)
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT x/y in local frames: metres * 1e4
MAX_POSITION_M = 1000.0


class MissionItemError(ValueError):
    """An item refused; result is the MAV_MISSION_RESULT to answer with."""

    def __init__(self, result: int, text: str) -> None:
        super().__init__(text)
        self.result = result


@dataclass(frozen=True, slots=True)
class RawItem:
    """One item as it travels, with x/y in natural units: degrees (global frames), metres (local),
    the raw param5/param6 (MISSION frame)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: float
    y: float
    z: float

    @classmethod
    def from_message(cls, msg: Any) -> RawItem:
        is_int = msg.get_type() == "MISSION_ITEM_INT"
        frame = msg.frame
        x, y = float(msg.x), float(msg.y)
        if is_int:
            if frame in GLOBAL_FRAMES or frame in RELATIVE_FRAMES:
                x, y = units.deg_from_deg_e7(msg.x), units.deg_from_deg_e7(msg.y)
            elif frame == mavlink.MAV_FRAME_LOCAL_NED:
                x, y = msg.x / LOCAL_SCALE, msg.y / LOCAL_SCALE
        return cls(
            msg.seq,
            frame,
            msg.command,
            msg.current,
            msg.autocontinue,
            (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)),
            x,
            y,
            float(msg.z),
        )

    def int_xy(self) -> tuple[int, int]:
        if self.frame in GLOBAL_FRAMES or self.frame in RELATIVE_FRAMES:
            return units.deg_e7_from_deg(self.x), units.deg_e7_from_deg(self.y)
        if self.frame == mavlink.MAV_FRAME_LOCAL_NED:
            return round(self.x * LOCAL_SCALE), round(self.y * LOCAL_SCALE)
        return int(self.x) if math.isfinite(self.x) else 0, int(self.y) if math.isfinite(
            self.y
        ) else 0

    def encode(self, mav: mavlink.MAVLink, target: tuple[int, int], as_int: bool):
        p = self.params
        if as_int:
            x, y = self.int_xy()
            return mav.mission_item_int_encode(
                target[0],
                target[1],
                self.seq,
                self.frame,
                self.command,
                self.current,
                self.autocontinue,
                *p,
                x,
                y,
                self.z,
                mavlink.MAV_MISSION_TYPE_MISSION,
            )
        return mav.mission_item_encode(
            target[0],
            target[1],
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            *p,
            self.x,
            self.y,
            self.z,
            mavlink.MAV_MISSION_TYPE_MISSION,
        )


def is_home_item(item: RawItem) -> bool:
    """ArduPilot-style tools (QGC WPL 110 files, MAVProxy) put home at seq 0 as an absolute-frame
    waypoint; MAVSDK and QGC's PX4-style plans start with a real item in a relative frame."""
    return (
        item.seq == 0
        and item.command == mavlink.MAV_CMD_NAV_WAYPOINT
        and item.frame in GLOBAL_FRAMES
    )


def _param(value: float, index: int, default: float = 0.0) -> float:
    if math.isnan(value):
        return default
    if not math.isfinite(value):
        raise MissionItemError(
            getattr(mavlink, f"MAV_MISSION_INVALID_PARAM{index}"),
            f"param{index}={value} not finite",
        )
    return value


def to_mission_item(
    raw: RawItem,
    origin: GeodeticOrigin,
    home: tuple[np.ndarray, float],
    count: int,
    seq_offset: int = 0,
) -> MissionItem:
    """One wire item -> MissionItem in arena NED (MissionItemError when refused).

    home: (home_ned_m, home altitude above the ellipsoid m). count: items the commander gets.
    seq_offset: 1 when a home item holds MAVLink seq 0 (commander seqs are 0-based list indices,
    MAVLink seqs are those + seq_offset; DO_JUMP targets are translated the same way).
    A takeoff without lat/lon (0, 0) climbs where it is: the commander uses only the altitude of
    a takeoff position, given here above home's north/east. Other position items without
    lat/lon get pos None ("here")."""
    if raw.command not in SUPPORTED_COMMANDS:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED, f"item {raw.seq}: command {raw.command} unsupported"
        )
    if raw.frame not in SUPPORTED_FRAMES:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"item {raw.seq}: frame {raw.frame} unsupported"
        )
    seq = raw.seq - seq_offset
    p1 = _param(raw.params[0], 1)
    p2 = _param(raw.params[1], 2)
    p3 = _param(raw.params[2], 3)
    p4 = raw.params[3]
    if math.isinf(p4):
        raise MissionItemError(mavlink.MAV_MISSION_INVALID_PARAM4, "param4 not finite")
    pos = None
    if raw.command in NAV_WITH_POSITION:
        pos = _position(raw, origin, home)
    if raw.command == mavlink.MAV_CMD_DO_JUMP:
        if not (0 <= p1 - seq_offset < count and p2 >= -1):
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM1,
                f"item {raw.seq}: jump to {p1:g} x{p2:g} refused",
            )
        p1 -= seq_offset
    if raw.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and not (p2 in (-1.0, -2.0) or 0 < p2 <= 20):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM2, f"item {raw.seq}: speed {p2:g} m/s refused"
        )
    if raw.command in (mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_DELAY) and p1 < 0:
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM1, f"item {raw.seq}: time {p1:g} s refused"
        )
    return MissionItem(seq, raw.command, pos, (p1, p2, p3, p4), bool(raw.autocontinue))


def _position(
    raw: RawItem, origin: GeodeticOrigin, home: tuple[np.ndarray, float]
) -> np.ndarray | None:
    home_ned_m, home_alt_m = home
    if raw.frame == mavlink.MAV_FRAME_MISSION:
        raise MissionItemError(
            mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
            f"item {raw.seq}: a position item needs a position frame",
        )
    if not all(math.isfinite(v) for v in (raw.x, raw.y, raw.z)):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM7, f"item {raw.seq}: position not finite"
        )
    if raw.frame == mavlink.MAV_FRAME_LOCAL_NED:
        pos = np.array([raw.x, raw.y, raw.z])
    else:
        alt = raw.z + home_alt_m if raw.frame in RELATIVE_FRAMES else raw.z
        no_latlon = raw.x == 0.0 and raw.y == 0.0
        try:
            if no_latlon:
                if raw.command != mavlink.MAV_CMD_NAV_TAKEOFF:
                    return None
                above_home = origin.to_geodetic(home_ned_m)
                down = origin.to_ned(above_home[0], above_home[1], alt)[2]
                return np.array([home_ned_m[0], home_ned_m[1], down])
            pos = origin.to_ned(raw.x, raw.y, alt)
        except ValueError as exc:
            raise MissionItemError(
                mavlink.MAV_MISSION_INVALID_PARAM5_X, f"item {raw.seq}: {exc}"
            ) from None
    if np.any(np.abs(pos) > MAX_POSITION_M):
        raise MissionItemError(
            mavlink.MAV_MISSION_INVALID_PARAM5_X,
            f"item {raw.seq}: {np.round(pos)} m from the arena origin",
        )
    return pos


@dataclass(slots=True)
class _Upload:
    peer: Hashable
    target: tuple[int, int]
    count: int
    items: list[RawItem]
    last_request_us: int
    retries: int = 0


Send = Callable[[mavlink.MAVLink_message, Hashable], None]


def _last_sent(up: _Upload) -> int:
    """The seq a GCS resends when it hears nothing more of an ended upload: the last item for a
    finished one, the last one that arrived for one cancelled midway."""
    return len(up.items) - 1


class MissionProtocol:
    """One mission's transfers. The endpoint calls `handle` with mission messages and `tick`
    every step; messages go out through `send(msg, peer)`."""

    def __init__(
        self,
        mav: mavlink.MAVLink,
        send: Send,
        set_mission: Callable[[list[MissionItem]], CommandResult],
        geodesy: Callable[[], tuple[GeodeticOrigin, np.ndarray, float]],
        on_refused: Callable[[str], None],
    ) -> None:
        self._mav = mav
        self._send = send
        self._set_mission = set_mission
        # () -> (origin, home_ned_m, home altitude above the ellipsoid m)
        self._geodesy = geodesy
        self._on_refused = on_refused
        self._upload: _Upload | None = None
        # The last ended upload (finished or cancelled) and its answer: a GCS whose MISSION_ACK
        # was lost resends the last item it sent, and hears the same answer again, not silence.
        self._finished: tuple[_Upload, int] | None = None
        self.items: list[RawItem] = []  # the accepted mission, as uploaded
        self.has_home_item = False

    @property
    def seq_offset(self) -> int:
        """MAVLink seq of the commander's item 0: 1 behind an ArduPilot-style home item."""
        return 1 if self.has_home_item else 0

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    def _ack(
        self,
        peer: Hashable,
        target: tuple[int, int],
        result: int,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
    ) -> None:
        self._send(self._mav.mission_ack_encode(target[0], target[1], result, mission_type), peer)

    def _request(self, up: _Upload, t_us: int) -> None:
        seq = len(up.items)
        self._send(
            self._mav.mission_request_int_encode(
                up.target[0], up.target[1], seq, mavlink.MAV_MISSION_TYPE_MISSION
            ),
            up.peer,
        )
        up.last_request_us = t_us

    def handle(self, msg: Any, peer: Hashable, t_us: int) -> None:
        kind = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", mavlink.MAV_MISSION_TYPE_MISSION)
        if mission_type != mavlink.MAV_MISSION_TYPE_MISSION and kind != "MISSION_ACK":
            self._ack(peer, src, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if kind == "MISSION_COUNT":
            self._start_upload(msg, peer, src, t_us)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(msg, peer, t_us)
        elif kind == "MISSION_REQUEST_LIST":
            self._send(
                self._mav.mission_count_encode(
                    src[0], src[1], len(self.items), mavlink.MAV_MISSION_TYPE_MISSION
                ),
                peer,
            )
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if not 0 <= msg.seq < len(self.items):
                self._ack(peer, src, mavlink.MAV_MISSION_INVALID_SEQUENCE)
                return
            self._send(
                self.items[msg.seq].encode(self._mav, src, kind == "MISSION_REQUEST_INT"), peer
            )
        elif kind == "MISSION_CLEAR_ALL":
            if self._upload is not None:
                self._ack(peer, src, mavlink.MAV_MISSION_DENIED)
                return
            result = self._set_mission([])
            if result.accepted:
                self.items, self.has_home_item, self._finished = [], False, None
                self._ack(peer, src, mavlink.MAV_MISSION_ACCEPTED)
            else:
                self._on_refused(result.text or "mission clear refused")
                self._ack(peer, src, mavlink.MAV_MISSION_DENIED)
        elif kind == "MISSION_ACK" and self._upload is not None and self._upload.peer == peer:
            # A GCS that gives up mid-upload says so with an ACK; the old mission stays.
            self._upload = None
        # Any other MISSION_ACK closes a download: nothing to keep.

    def _start_upload(self, msg, peer: Hashable, src: tuple[int, int], t_us: int) -> None:
        up = self._upload
        if up is not None and up.peer != peer:
            self._ack(peer, src, mavlink.MAV_MISSION_DENIED)
            return
        if msg.count > MAX_ITEMS:
            self._upload = None
            self._on_refused(f"mission of {msg.count} items: at most {MAX_ITEMS}")
            self._ack(peer, src, mavlink.MAV_MISSION_NO_SPACE)
            return
        if msg.count == 0:
            self._upload = None
            self._finish(_Upload(peer, src, 0, [], t_us))
            return
        self._upload = _Upload(peer, src, int(msg.count), [], t_us)
        self._finished = None
        self._request(self._upload, t_us)

    def _item(self, msg, peer: Hashable, t_us: int) -> None:
        up = self._upload
        if up is None or up.peer != peer:
            done = self._finished
            if up is None and done and done[0].peer == peer and msg.seq == _last_sent(done[0]):
                self._ack(peer, done[0].target, done[1])  # our ACK was lost: say it again
            return  # a late duplicate of a finished upload, or someone else's
        expected = len(up.items)
        if msg.seq != expected:
            # Ahead: the wanted item was lost. Behind: our request for it was, and the GCS
            # resends what it last sent. Either way, ask for the wanted one again.
            self._request(up, t_us)
            return
        up.items.append(RawItem.from_message(msg))
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up, t_us)
        else:
            self._upload = None
            self._finish(up)

    def _finish(self, up: _Upload) -> None:
        origin, home_ned_m, home_alt = self._geodesy()
        home = bool(up.items) and is_home_item(up.items[0])
        offset = 1 if home else 0
        flown = up.items[offset:]
        try:
            items = [
                to_mission_item(r, origin, (home_ned_m, home_alt), len(flown), offset)
                for r in flown
            ]
        except MissionItemError as exc:
            self._on_refused(str(exc))
            self._answer(up, exc.result)
            return
        result = self._set_mission(items)
        if not result.accepted:
            self._on_refused(result.text or "mission refused")
            self._answer(up, mavlink.MAV_MISSION_DENIED)
            return
        self.items, self.has_home_item = list(up.items), home
        self._answer(up, mavlink.MAV_MISSION_ACCEPTED)

    def _answer(self, up: _Upload, result: int) -> None:
        self._finished = (up, result)
        self._ack(up.peer, up.target, result)

    def tick(self, t_us: int) -> None:
        """Re-request a lost item, or give up, on the vehicle clock."""
        up = self._upload
        if up is None or t_us - up.last_request_us < ITEM_TIMEOUT_US:
            return
        if up.retries >= MAX_RETRIES:
            self._upload = None
            self._on_refused(f"mission upload timed out at item {len(up.items)}")
            self._answer(up, mavlink.MAV_MISSION_OPERATION_CANCELLED)
            return
        up.retries += 1
        self._request(up, t_us)
