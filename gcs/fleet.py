"""The fleet library: links, vehicle discovery, state, and commands with per-vehicle results.

    with Fleet(["udpin:0.0.0.0:14550"]) as fleet:
        fleet.wait_for_vehicles(3, timeout_s=10.0)
        for r in fleet.arm("all").values():
            print(r.line())

Threads (the thin shell around pure parts): one receive thread per link, a 1 Hz GCS HEARTBEAT
thread, and a stream thread that keeps setpoint and manual-control streams alive. Requests to
several vehicles run in parallel, so one silent vehicle costs its own timeout, not everyone's.
Targets: an int system id, a list of them, "all", a comma list "1,2,3", or a group name.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Protocol

import dialect
from dialect import mavlink
from gcs import flock_protocol, mission_protocol, param_protocol
from gcs import mavlink_units as mu
from gcs.files.mission_item import GLOBAL_FRAMES, MissionItem
from gcs.identity import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from gcs.links import Link, open_link, pack_message
from gcs.modes import custom_mode_from_name
from gcs.results import VehicleResult, result_name
from gcs.signing import keep_up_with_clock, sign_with
from gcs.spread import (
    KEEP_OUT_M,
    SPACING_M,
    conflict_text,
    conflicts,
    formation_offsets,
    mission_points,
    spread_points,
)
from gcs.vehicle_state import VehicleState

Target = int | str | Sequence[int] | None

# SET_POSITION_TARGET_LOCAL_NED type_mask bits (POSITION_TARGET_TYPEMASK)
_IGNORE_POS = 0b111
_IGNORE_VEL = 0b111 << 3
_IGNORE_ACC = 0b111 << 6
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11
_MAX_PARALLEL = 64
STREAM_KINDS = ("velocity", "position", "manual")
_STREAM_ALIASES = {"setpoint": "velocity"}


class Recorder(Protocol):
    """Where the fleet hands every message it receives or sends (see gcs.telemetry_log)."""

    def record(self, msg: Any, outgoing: bool) -> None: ...


class Subscription:
    """A queue of received messages from one system (or all) of some types (or all)."""

    def __init__(self, fleet: Fleet, sysid: int | None, types: Iterable[str] | None) -> None:
        self.fleet = fleet
        self.sysid = sysid
        self.types = frozenset(types) if types is not None else None
        self.queue: queue.Queue[Any] = queue.Queue(maxsize=100_000)
        self.dropped = 0

    def wants(self, msg: Any) -> bool:
        if self.sysid is not None and msg.get_srcSystem() != self.sysid:
            return False
        return self.types is None or msg.get_type() in self.types

    def offer(self, msg: Any) -> None:
        try:
            self.queue.put_nowait(msg)
        except queue.Full:
            self.dropped += 1  # a slow reader must never stall the receive thread

    def get(self, timeout_s: float) -> Any | None:
        try:
            return self.queue.get(timeout=max(timeout_s, 0.0))
        except queue.Empty:
            return None

    def expect(self, predicate: Callable[[Any], bool], timeout_s: float) -> Any | None:
        """First message satisfying predicate within timeout_s, else None."""
        deadline = self.fleet.clock() + timeout_s
        while True:
            remaining = deadline - self.fleet.clock()
            if remaining <= 0 or self.fleet._stop.is_set():
                return None
            msg = self.get(remaining)
            if msg is not None and predicate(msg):
                return msg

    def send(self, msg: Any) -> None:
        """Send to this subscription's vehicle."""
        if self.sysid is None:
            raise ValueError("send needs a subscription bound to one system id")
        self.fleet.send(self.sysid, msg)

    def close(self) -> None:
        self.fleet._unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Fleet:
    """A GCS for many vehicles over one or more MAVLink links."""

    def __init__(
        self,
        connections: Sequence[str],
        *,
        sysid: int = GCS_SYSTEM_ID,
        compid: int = GCS_COMPONENT_ID,
        groups: dict[str, Sequence[int]] | None = None,
        recorder: Recorder | None = None,
        clock: Callable[[], float] = time.monotonic,
        heartbeat_hz: float = 1.0,
        stream_hz: float = 20.0,
        timeout_s: float = 1.0,
        retries: int = 3,
        ask_origin: bool = True,
        signing_key: bytes | None = None,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        if not connections:
            raise ValueError("at least one connection string is needed")
        if not 1 <= sysid <= 255 or not 0 <= compid <= 255:
            raise ValueError(f"bad GCS identity {sysid}/{compid}")
        if stream_hz < 10.0:
            raise ValueError(f"stream_hz {stream_hz} below the 10 Hz a setpoint stream needs")
        self.sysid, self.compid = sysid, compid
        self.clock = clock
        self.timeout_s, self.retries = timeout_s, retries
        self.ask_origin = ask_origin
        self.heartbeat_period_s = 1.0 / heartbeat_hz
        self.stream_period_s = 1.0 / stream_hz
        self.groups: dict[str, list[int]] = {k: list(v) for k, v in (groups or {}).items()}
        self.recorder = recorder
        # Several vehicles sent to points closer than this are refused (unless forced): the
        # vehicles' SEP_KEEPOUT.
        self.keep_out_m = KEEP_OUT_M
        self.links: list[Link] = []
        try:
            for spec in connections:
                self.links.append(open_link(spec))
        except Exception:
            for link in self.links:
                link.close()
            raise
        self._packer = dialect.codec(sysid, compid)
        # With a key, everything we send is signed (MAVLink 2); what vehicles send is read
        # whether signed or not, so a fleet may mix signed and unsigned vehicles.
        self.signing_key = signing_key
        self.wall_clock = wall_clock
        if signing_key is not None:
            sign_with(self._packer, signing_key, wall_clock())
        self._pack_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._states: dict[int, VehicleState] = {}
        self._link_of: dict[int, Link] = {}
        self._subs: list[Subscription] = []
        self._streams: dict[tuple[int, str], Callable[[], Any]] = {}
        self._stream_lock = threading.Lock()
        self.stream_sent: dict[tuple[int, str], int] = {}
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._t0_s = clock()
        self.messages_received = 0
        self.link_errors: list[str] = []
        # Parameter names per vehicle, from its last complete list (param_list).
        self.param_names: dict[int, frozenset[str]] = {}
        # False pauses the GCS HEARTBEAT (to exercise a vehicle's GCS-loss failsafe).
        self.heartbeat_enabled = True

    # ---- lifecycle -----------------------------------------------------------------------------
    def start(self) -> Fleet:
        if self._threads:
            return self
        for link in self.links:
            self._spawn(self._rx_loop, f"gcs-rx-{link.spec}", link)
        self._spawn(self._heartbeat_loop, "gcs-heartbeat")
        self._spawn(self._stream_loop, "gcs-streams")
        return self

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        for link in self.links:
            link.close()
        self._threads.clear()

    def __enter__(self) -> Fleet:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _spawn(self, fn: Callable[..., None], name: str, *args: Any) -> None:
        t = threading.Thread(target=fn, args=args, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    # ---- receive -------------------------------------------------------------------------------
    def _rx_loop(self, link: Link) -> None:
        while not self._stop.is_set() and not link.closed:
            try:
                msgs = link.receive(0.1)
            except OSError as exc:
                if not self._stop.is_set():
                    # Kept for the caller to see (a serial adapter unplugged, a TCP peer gone).
                    self.link_errors.append(f"{link.spec}: {exc}")
                return
            for msg in msgs:
                self._on_message(msg, link)

    def _on_message(self, msg: Any, link: Link) -> None:
        src = msg.get_srcSystem()
        self.messages_received += 1
        if self.recorder is not None:
            self.recorder.record(msg, outgoing=False)
        if src == self.sysid:
            return  # our own traffic echoed back (e.g. a broadcast link)
        now = self.clock()
        with self._state_lock:
            state = self._states.get(src)
            if state is None:
                state = self._states[src] = VehicleState(sysid=src)
            was_heard = state.last_heartbeat_s is not None
            state.apply(msg, now)
            self._link_of[src] = link
            subs = list(self._subs)
            discovered = not was_heard and state.last_heartbeat_s is not None
        for sub in subs:
            if sub.wants(msg):
                sub.offer(msg)
        if discovered and self.ask_origin and state.origin is None:
            # The vehicle sends its origin on change and on request (docs/mavlink_contract.md); ask
            # once, as MAVSDK does, so positions in lat/lon (missions, truth) can be placed.
            self._spawn(self._ask_origin, f"gcs-origin-{src}", src)

    def subscribe(
        self, sysid: int | None = None, types: Iterable[str] | None = None
    ) -> Subscription:
        """Raw message inspection: a queue of what arrives from sysid (None: all) of these types."""
        sub = Subscription(self, sysid, types)
        with self._state_lock:
            self._subs.append(sub)
        return sub

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._state_lock:
            if sub in self._subs:
                self._subs.remove(sub)

    # ---- vehicles and targets ------------------------------------------------------------------
    def vehicles(self) -> list[int]:
        """System ids of the vehicles heard (a non-GCS HEARTBEAT), sorted."""
        with self._state_lock:
            return sorted(s for s, st in self._states.items() if st.last_heartbeat_s is not None)

    def state(self, sysid: int) -> VehicleState:
        with self._state_lock:
            if sysid not in self._states:
                raise KeyError(f"vehicle {sysid} has not been heard")
            return self._states[sysid]

    def states(self) -> dict[int, VehicleState]:
        with self._state_lock:
            return {s: st for s, st in self._states.items() if st.last_heartbeat_s is not None}

    def resolve_targets(self, target: Target) -> list[int]:
        """System ids a target names. Unknown group names and bad ids raise ValueError."""
        if target is None or (isinstance(target, str) and target.strip().lower() == "all"):
            return self.vehicles()
        if isinstance(target, int):
            ids = [target]
        elif isinstance(target, str):
            text = target.strip()
            if text in self.groups:
                ids = list(self.groups[text])
            else:
                ids = []
                for part in text.split(","):
                    part = part.strip()
                    if part in self.groups:
                        ids += self.groups[part]
                    elif part.isdigit():
                        ids.append(int(part))
                    else:
                        known = ", ".join(sorted(self.groups)) or "none defined"
                        raise ValueError(
                            f"target {part!r} is neither a system id nor a group ({known})"
                        )
        else:
            ids = [int(x) for x in target]
        for i in ids:
            if not 1 <= i <= 255:
                raise ValueError(f"system id {i} out of range 1..255")
        return sorted(set(ids))

    def wait_for_vehicles(self, count: int, timeout_s: float) -> list[int]:
        """Block until at least count vehicles are heard or timeout_s passes; the ids heard."""
        deadline = self.clock() + timeout_s
        while self.clock() < deadline and len(self.vehicles()) < count:
            self._stop.wait(0.02)
        return self.vehicles()

    def wait_until(
        self,
        target: Target,
        predicate: Callable[[VehicleState], bool],
        timeout_s: float,
        description: str = "condition",
        reached_status: str = "REACHED",
    ) -> dict[int, VehicleResult]:
        """Wait until predicate(state) holds for each targeted vehicle (each result on its own)."""
        ids = self.resolve_targets(target)
        start = self.clock()
        pending = set(ids)
        done: dict[int, VehicleResult] = {}
        while pending:
            now = self.clock()
            with self._state_lock:
                snapshot = {s: self._states.get(s) for s in pending}
            for sysid, st in snapshot.items():
                if st is not None and predicate(st):
                    done[sysid] = VehicleResult(
                        sysid, True, reached_status, 1, now - start, description
                    )
                    pending.discard(sysid)
            if not pending or now - start >= timeout_s:
                break
            self._stop.wait(0.02)
        for sysid in pending:
            done[sysid] = VehicleResult(
                sysid, False, "TIMEOUT", 1, self.clock() - start, f"{description} not reached"
            )
        return dict(sorted(done.items()))

    # ---- send ----------------------------------------------------------------------------------
    @property
    def mav(self) -> Any:
        """The packer whose *_encode methods build messages to pass to `send`."""
        return self._packer

    def time_boot_ms(self) -> int:
        return int((self.clock() - self._t0_s) * 1000) & 0xFFFFFFFF

    def send(self, sysid: int | None, msg: Any) -> None:
        """Pack and send msg to vehicle sysid over the link it was heard on (None: every peer)."""
        with self._pack_lock:
            data = pack_message(self._packer, msg)
        if self.recorder is not None:
            self.recorder.record(msg, outgoing=True)
        if sysid is None:
            for link in self.links:
                link.send(data, None)
            return
        target_link = self._link_of.get(sysid)
        if target_link is None:
            raise LookupError(f"no link to vehicle {sysid}: it has not been heard")
        target_link.send(data, sysid)

    def _ask_origin(self, sysid: int) -> None:
        with self._stop_guard():
            self.command_long(
                sysid,
                mavlink.MAV_CMD_REQUEST_MESSAGE,
                (mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,),
                retries=1,
            )

    @contextlib.contextmanager
    def _stop_guard(self) -> Iterator[None]:
        """Background requests end quietly when the fleet closes under them."""
        try:
            yield
        except (OSError, LookupError):
            if not self._stop.is_set():
                raise

    def _send_quietly(self, sysid: int | None, msg: Any) -> bool:
        """send() for the background loops: a dead link is noted in link_errors, once per
        kind of error, and the loop goes on serving the other vehicles."""
        try:
            self.send(sysid, msg)
            return True
        except OSError as exc:
            text = f"send to {sysid if sysid is not None else 'all'}: {exc}"
            if text not in self.link_errors:
                self.link_errors.append(text)
            return False

    def _heartbeat_loop(self) -> None:
        while not self._stop.is_set():
            with self._pack_lock:
                keep_up_with_clock(self._packer, self.wall_clock())
            if self.heartbeat_enabled:
                hb = self._packer.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS,
                    mavlink.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink.MAV_STATE_ACTIVE,
                )
                self._send_quietly(None, hb)
            self._stop.wait(self.heartbeat_period_s)

    # ---- per-vehicle fan-out -------------------------------------------------------------------
    def for_each(
        self, target: Target, fn: Callable[[int], VehicleResult]
    ) -> dict[int, VehicleResult]:
        """Run fn(sysid) for every targeted vehicle in parallel; results by system id."""
        ids = self.resolve_targets(target)
        results: dict[int, VehicleResult] = {}
        unknown = [i for i in ids if i not in self._link_of]
        for i in unknown:
            results[i] = VehicleResult(i, False, "NO_LINK", 0, 0.0, "vehicle not heard")
        known = [i for i in ids if i in self._link_of]

        def guarded(sysid: int) -> VehicleResult:
            start = self.clock()
            try:
                return fn(sysid)
            except OSError as exc:  # the link died under the request (TCP reset, serial gone)
                return VehicleResult(sysid, False, "LINK_ERROR", 1, self.clock() - start, f"{exc}")

        if len(known) == 1:
            results[known[0]] = guarded(known[0])
        elif known:
            with ThreadPoolExecutor(max_workers=min(len(known), _MAX_PARALLEL)) as pool:
                for sysid, res in zip(known, pool.map(guarded, known), strict=True):
                    results[sysid] = res
        return dict(sorted(results.items()))

    # ---- commands ------------------------------------------------------------------------------
    def command_long(
        self,
        target: Target,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float | None = None,
        retries: int | None = None,
    ) -> dict[int, VehicleResult]:
        """COMMAND_LONG to each target, resent (confirmation + 1) until a COMMAND_ACK arrives."""
        p = _seven(params)

        def build(sysid: int, confirmation: int) -> Any:
            compid = self.autopilot_compid(sysid)
            return self._packer.command_long_encode(sysid, compid, command, confirmation, *p)

        return self.for_each(target, lambda s: self._command(s, command, build, timeout_s, retries))

    def command_int(
        self,
        target: Target,
        command: int,
        frame: int,
        params: Sequence[float],
        x: int,
        y: int,
        z: float,
        *,
        timeout_s: float | None = None,
        retries: int | None = None,
    ) -> dict[int, VehicleResult]:
        """COMMAND_INT (positions as ints: 1e7 deg or 1e4 m) with the same ACK/retry handling."""
        if len(params) > 4:
            raise ValueError(f"COMMAND_INT has 4 float parameters, got {len(params)}")
        p = [float(v) for v in params] + [math.nan] * (4 - len(params))

        def build(sysid: int, _confirmation: int) -> Any:
            compid = self.autopilot_compid(sysid)
            return self._packer.command_int_encode(
                sysid, compid, frame, command, 0, 0, p[0], p[1], p[2], p[3], x, y, z
            )

        return self.for_each(target, lambda s: self._command(s, command, build, timeout_s, retries))

    def autopilot_compid(self, sysid: int) -> int:
        """The component id the vehicle's autopilot was heard from (1 until heard)."""
        with self._state_lock:
            st = self._states.get(sysid)
            return st.compid if st is not None else 1

    def _command(
        self,
        sysid: int,
        command: int,
        build: Callable[[int, int], Any],
        timeout_s: float | None,
        retries: int | None,
    ) -> VehicleResult:
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        retries = self.retries if retries is None else retries
        start = self.clock()

        def is_ack(m: Any) -> bool:
            return m.command == command and getattr(m, "target_system", 0) in (0, self.sysid)

        with self.subscribe(sysid, ("COMMAND_ACK",)) as sub:
            for attempt in range(1, retries + 2):
                sub.send(build(sysid, attempt - 1))
                deadline = self.clock() + timeout_s
                while True:
                    ack = sub.expect(is_ack, deadline - self.clock())
                    if ack is None:
                        break
                    if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                        # The vehicle is working on it; a final ACK follows, so keep listening.
                        deadline = self.clock() + timeout_s
                        continue
                    return VehicleResult(
                        sysid,
                        ack.result == mavlink.MAV_RESULT_ACCEPTED,
                        result_name(ack.result),
                        attempt,
                        self.clock() - start,
                    )
        return VehicleResult(
            sysid, False, "TIMEOUT", retries + 1, self.clock() - start, "no COMMAND_ACK"
        )

    def arm(self, target: Target, force: bool = False, **kw: Any) -> dict[int, VehicleResult]:
        return self.command_long(
            target,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            (1, 21196 if force else 0),
            **kw,
        )

    def disarm(self, target: Target, force: bool = False, **kw: Any) -> dict[int, VehicleResult]:
        return self.command_long(
            target,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            (0, 21196 if force else 0),
            **kw,
        )

    def set_mode(self, target: Target, name: str, **kw: Any) -> dict[int, VehicleResult]:
        """DO_SET_MODE with the whole custom_mode in param2, as QGC sends it: a number no vehicle
        can read in another layout (a small one is PX4's main mode to MAVSDK and ArduCopter's
        mode to MAVProxy, docs/interop.md). ValueError for unknown names."""
        return self.command_long(
            target,
            mavlink.MAV_CMD_DO_SET_MODE,
            (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode_from_name(name)),
            **kw,
        )

    def takeoff(self, target: Target, alt_m: float, **kw: Any) -> dict[int, VehicleResult]:
        """NAV_TAKEOFF to alt_m metres above home (param7), as the contract states."""
        if not math.isfinite(alt_m) or alt_m <= 0.0:
            raise ValueError(f"takeoff altitude {alt_m} m must be positive")
        return self.command_long(
            target,
            mavlink.MAV_CMD_NAV_TAKEOFF,
            (0, 0, 0, math.nan, math.nan, math.nan, alt_m),
            **kw,
        )

    def land(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        return self.command_long(
            target,
            mavlink.MAV_CMD_NAV_LAND,
            (0, 0, 0, math.nan, math.nan, math.nan, math.nan),
            **kw,
        )

    def return_to_launch(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        return self.command_long(target, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), **kw)

    def mission_start(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        return self.command_long(target, mavlink.MAV_CMD_MISSION_START, (0, 0), **kw)

    def setup_signing(self, target: Target, enable: bool = True) -> dict[int, VehicleResult]:
        """SETUP_SIGNING with our key (enable) or all zeros (turn signing off) to each target.
        MAVLink gives SETUP_SIGNING no ACK; our vehicles answer with a STATUSTEXT ("signing on
        for system N", or "signing: <why not>"), which is the result here. The vehicle takes a
        key only over a link it trusts and never while armed."""
        if enable and self.signing_key is None:
            raise ValueError("no signing key: start the GCS with --signing-key")
        key = list(self.signing_key or b"") if enable else [0] * 32
        want = "signing on" if enable else "signing off"

        def one(sysid: int) -> VehicleResult:
            start = self.clock()
            with self._pack_lock:
                stamp = self._packer.signing.timestamp if enable else 0
            msg = self._packer.setup_signing_encode(sysid, self.autopilot_compid(sysid), key, stamp)
            with self.subscribe(sysid, ("STATUSTEXT",)) as sub:
                for attempt in range(1, self.retries + 2):
                    sub.send(msg)
                    text = sub.expect(lambda m: m.text.startswith("signing"), self.timeout_s)
                    if text is not None:
                        ok = text.text.startswith(want)
                        status = "ACCEPTED" if ok else "DENIED"
                        detail = "" if ok else text.text
                        return VehicleResult(
                            sysid, ok, status, attempt, self.clock() - start, detail
                        )
            return VehicleResult(
                sysid, False, "TIMEOUT", self.retries + 1, self.clock() - start, "no answer"
            )

        return self.for_each(target, one)

    def goto(
        self,
        target: Target,
        pos_ned_m: Sequence[float],
        yaw_rad: float | None = None,
        *,
        spread: str | None = None,
        spacing_m: float = SPACING_M,
        force: bool = False,
        **kw: Any,
    ) -> dict[int, VehicleResult]:
        """Fly to an arena NED point (metres); several vehicles with `spread` go to the points of
        that pattern about it (gcs.spread), in system id order. Each result's value: the point
        its vehicle was sent to.

        Several vehicles sent to points closer than keep_out_m are refused, every one of them,
        with nothing sent (force: send anyway; each vehicle's separation then keeps them
        apart). With the vehicle's GPS_GLOBAL_ORIGIN known this is DO_REPOSITION (COMMAND_INT,
        ACKed); without it, a SET_POSITION_TARGET_LOCAL_NED confirmed by the vehicle's
        POSITION_TARGET_LOCAL_NED echo.
        """
        north, east, down = (float(v) for v in pos_ned_m)
        if not all(math.isfinite(v) for v in (north, east, down)):
            raise ValueError(f"goto position {pos_ned_m} must be finite")
        ids = self.resolve_targets(target)
        if spread is not None:
            here = {i: self._known_position(i) for i in ids}
            points = spread_points((north, east, down), ids, spread, spacing_m, here)
        else:
            points = {i: (north, east, down) for i in ids}
        refused = self._refuse_conflicts({i: [p] for i, p in points.items()}, force, "goto")
        if refused:
            return refused
        yaw = math.nan if yaw_rad is None else float(yaw_rad)
        results = self.for_each(ids, lambda s: self._goto_one(s, points[s], yaw, **kw))
        # Each result carries the point its vehicle was sent to.
        return {i: dataclasses.replace(r, value=points[i]) for i, r in results.items()}

    def _known_position(self, sysid: int) -> tuple[float, float, float] | None:
        with self._state_lock:
            st = self._states.get(sysid)
            return None if st is None else st.pos_ned_m

    def formation_offsets(
        self, target: Target, pattern: str, spacing_m: float = SPACING_M
    ) -> dict[int, tuple[float, float, float]]:
        """A pattern's offsets for the targets, each the slot nearest to where it flies now."""
        ids = self.resolve_targets(target)
        return formation_offsets({i: self._known_position(i) for i in ids}, pattern, spacing_m)

    def _refuse_conflicts(
        self, points: Mapping[int, Sequence[Sequence[float]]], force: bool, what: str
    ) -> dict[int, VehicleResult]:
        """REFUSED for every targeted vehicle when two of them would be sent closer than the
        keep-out (nothing is sent then); {} when the points are clear or force is set."""
        if force or len(points) < 2:
            return {}
        found = conflicts(points, self.keep_out_m)
        if not found:
            return {}
        text = f"{what} refused: {conflict_text(found, self.keep_out_m)}; spread or force"
        return {i: VehicleResult(i, False, "REFUSED", 0, 0.0, text) for i in sorted(points)}

    def _goto_one(
        self, sysid: int, point: tuple[float, float, float], yaw: float, **kw: Any
    ) -> VehicleResult:
        origin = self.request_origin(sysid)
        if origin is None:
            return self._position_target(sysid, point, yaw, **kw)
        lat, lon, alt = origin.to_geodetic(point)

        def build(s: int, _c: int) -> Any:
            return self._packer.command_int_encode(
                s,
                self.autopilot_compid(s),
                mavlink.MAV_FRAME_GLOBAL,
                mavlink.MAV_CMD_DO_REPOSITION,
                0,
                0,
                -1,
                mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
                0,
                yaw,
                mu.dege7_from_deg(lat),
                mu.dege7_from_deg(lon),
                alt,
            )

        return self._command(
            sysid, mavlink.MAV_CMD_DO_REPOSITION, build, kw.get("timeout_s"), kw.get("retries")
        )

    def request_origin(self, sysid: int, timeout_s: float | None = None) -> Any:
        """The vehicle's GeodeticOrigin, asked for with REQUEST_MESSAGE(GPS_GLOBAL_ORIGIN) when
        not yet heard; None when the vehicle has none (or does not answer)."""
        origin = self.state(sysid).origin
        if origin is not None:
            return origin
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        ask = self.command_long(
            sysid,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            (mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,),
            timeout_s=timeout_s,
            retries=1,
        )[sysid]
        if ask.ok:
            self.wait_until(sysid, lambda st: st.origin is not None, timeout_s)
        return self.state(sysid).origin

    def _position_target(
        self,
        sysid: int,
        pos: tuple[float, float, float],
        yaw: float,
        timeout_s: float | None = None,
        retries: int | None = None,
    ) -> VehicleResult:
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        retries = self.retries if retries is None else retries
        mask = (
            _IGNORE_VEL | _IGNORE_ACC | _IGNORE_YAW_RATE | (_IGNORE_YAW if math.isnan(yaw) else 0)
        )
        start = self.clock()

        def echoed(m: Any) -> bool:
            return all(abs(a - b) < 0.01 for a, b in zip((m.x, m.y, m.z), pos, strict=True))

        with self.subscribe(sysid, ("POSITION_TARGET_LOCAL_NED",)) as sub:
            for attempt in range(1, retries + 2):
                sub.send(
                    self._packer.set_position_target_local_ned_encode(
                        self.time_boot_ms(),
                        sysid,
                        self.autopilot_compid(sysid),
                        mavlink.MAV_FRAME_LOCAL_NED,
                        mask,
                        *pos,
                        0,
                        0,
                        0,
                        0,
                        0,
                        0,
                        0.0 if math.isnan(yaw) else yaw,
                        0,
                    )
                )
                if sub.expect(echoed, timeout_s) is not None:
                    return VehicleResult(
                        sysid,
                        True,
                        "ACCEPTED",
                        attempt,
                        self.clock() - start,
                        "setpoint echoed by POSITION_TARGET_LOCAL_NED",
                    )
        return VehicleResult(
            sysid, False, "TIMEOUT", retries + 1, self.clock() - start, "setpoint not echoed"
        )

    # ---- streams (velocity setpoints, manual control) ------------------------------------------
    def start_velocity(
        self,
        target: Target,
        v_mps: Sequence[float],
        yaw_rate_radps: float | None = None,
        frame: str = "ned",
    ) -> list[int]:
        """Stream a velocity setpoint (SET_POSITION_TARGET_LOCAL_NED) at stream_hz until
        stop_streams. frame 'ned' (arena) or 'body' (MAV_FRAME_BODY_NED: forward, right, down).
        Returns the system ids streamed to."""
        vx, vy, vz = (float(v) for v in v_mps)
        if not all(math.isfinite(v) for v in (vx, vy, vz)):
            raise ValueError(f"velocity {v_mps} must be finite")
        frames = {"ned": mavlink.MAV_FRAME_LOCAL_NED, "body": mavlink.MAV_FRAME_BODY_NED}
        if frame not in frames:
            raise ValueError(f"frame {frame!r}: use 'ned' or 'body'")
        mask = _IGNORE_POS | _IGNORE_ACC | _IGNORE_YAW
        if yaw_rate_radps is None:
            mask |= _IGNORE_YAW_RATE
        rate = 0.0 if yaw_rate_radps is None else float(yaw_rate_radps)
        ids = [i for i in self.resolve_targets(target) if i in self._link_of]
        for sysid in ids:
            compid = self.autopilot_compid(sysid)

            def build(s: int = sysid, c: int = compid) -> Any:
                return self._packer.set_position_target_local_ned_encode(
                    self.time_boot_ms(),
                    s,
                    c,
                    frames[frame],
                    mask,
                    0,
                    0,
                    0,
                    vx,
                    vy,
                    vz,
                    0,
                    0,
                    0,
                    0,
                    rate,
                )

            self._set_stream(sysid, "velocity", build)
        return ids

    def start_position(
        self, target: Target, pos_ned_m: Sequence[float], yaw_rad: float = math.nan
    ) -> list[int]:
        """Stream a position setpoint (SET_POSITION_TARGET_LOCAL_NED, arena NED, yaw unless NaN)
        at stream_hz until stop_streams; starting it again moves the point. Returns the system
        ids streamed to."""
        pos = tuple(float(v) for v in pos_ned_m)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise ValueError(f"position {pos_ned_m} must be three finite numbers")
        mask = _IGNORE_VEL | _IGNORE_ACC | _IGNORE_YAW_RATE
        if math.isnan(yaw_rad):
            mask |= _IGNORE_YAW
        yaw = 0.0 if math.isnan(yaw_rad) else float(yaw_rad)
        ids = [i for i in self.resolve_targets(target) if i in self._link_of]
        for sysid in ids:
            compid = self.autopilot_compid(sysid)

            def build(s: int = sysid, c: int = compid) -> Any:
                return self._packer.set_position_target_local_ned_encode(
                    self.time_boot_ms(), s, c, mavlink.MAV_FRAME_LOCAL_NED, mask,
                    *pos, 0, 0, 0, 0, 0, 0, yaw, 0,
                )  # fmt: skip

            self._set_stream(sysid, "position", build)
        return ids

    def start_manual(
        self, target: Target, x: float, y: float, z: float, r: float, buttons: int = 0
    ) -> list[int]:
        """Stream MANUAL_CONTROL: x pitch, y roll, r yaw in -1..1; z throttle 0..1."""
        for name, v, lo in (("x", x, -1.0), ("y", y, -1.0), ("z", z, 0.0), ("r", r, -1.0)):
            if not lo <= v <= 1.0:
                raise ValueError(f"manual {name}={v} outside {lo}..1")
        ids = [i for i in self.resolve_targets(target) if i in self._link_of]
        xi, yi, zi, ri = (round(v * 1000) for v in (x, y, z, r))
        for sysid in ids:

            def build(s: int = sysid) -> Any:
                return self._packer.manual_control_encode(s, xi, yi, zi, ri, buttons)

            self._set_stream(sysid, "manual", build)
        return ids

    def stop_streams(self, target: Target = "all", kind: str | None = None) -> None:
        """Stop the velocity-setpoint ('velocity'), manual ('manual') or all (None) streams to
        the targets. ValueError for any other kind."""
        if kind is not None:
            kind = _STREAM_ALIASES.get(kind, kind)
            if kind not in STREAM_KINDS:
                raise ValueError(f"stream kind {kind!r}: use one of {', '.join(STREAM_KINDS)}")
        ids = set(self.resolve_targets(target))
        with self._stream_lock:
            for key in list(self._streams):
                if key[0] in ids and (kind is None or key[1] == kind):
                    del self._streams[key]

    def _set_stream(self, sysid: int, kind: str, build: Callable[[], Any]) -> None:
        with self._stream_lock:
            self._streams[(sysid, kind)] = build
            self.send(sysid, build())  # the first setpoint goes out now, not a period later
            self.stream_sent[(sysid, kind)] = self.stream_sent.get((sysid, kind), 0) + 1

    def _stream_loop(self) -> None:
        next_s = self.clock()
        while not self._stop.is_set():
            next_s += self.stream_period_s
            with self._stream_lock:
                for key, build in self._streams.items():
                    if self._send_quietly(key[0], build()):
                        self.stream_sent[key] = self.stream_sent.get(key, 0) + 1
            delay = next_s - self.clock()
            if delay < -self.stream_period_s:
                next_s = self.clock()  # fell far behind (suspended?): do not burst to catch up
            self._stop.wait(max(delay, 0.0))

    # ---- missions and parameters (protocols in their own modules) ------------------------------
    def mission_upload(
        self, target: Target, items: Sequence[Any], *, force: bool = False, **kw: Any
    ) -> dict[int, VehicleResult]:
        """Upload one mission to every target. Several vehicles flying the same positions are
        refused unless forced (see goto)."""
        return self.mission_upload_each(
            {i: items for i in self.resolve_targets(target)}, force=force, **kw
        )

    def mission_upload_each(
        self, missions: Mapping[int, Sequence[Any]], *, force: bool = False, **kw: Any
    ) -> dict[int, VehicleResult]:
        """Upload each vehicle its own mission; refused (nothing sent) when two of them would
        send vehicles to points closer than the keep-out, unless forced."""
        # Checked before anything is sent: a bad list must not start an upload it cannot finish.
        for items in missions.values():
            bad = [i for i, it in enumerate(items) if not isinstance(it, MissionItem)]
            if bad:
                raise ValueError(f"mission items {bad} are not MissionItem")
            if len(items) > 0xFFFF:
                raise ValueError(f"{len(items)} items: MISSION_COUNT holds at most 65535")
        global_items = any(it.frame in GLOBAL_FRAMES for items in missions.values() for it in items)
        points = {
            i: mission_points(items, self.request_origin(i) if global_items else None)
            for i, items in missions.items()
        }
        refused = self._refuse_conflicts(points, force, "mission upload")
        if refused:
            return refused
        return self.for_each(
            list(missions), lambda s: mission_protocol.upload(self, s, missions[s], **kw)
        )

    def mission_download(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        return self.for_each(target, lambda s: mission_protocol.download(self, s, **kw))

    def mission_clear(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        return self.for_each(target, lambda s: mission_protocol.clear(self, s, **kw))

    def param_list(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        """Every parameter of each target; a complete list is kept, so that a get or set of a
        name the vehicle does not have fails at once."""
        results = self.for_each(target, lambda s: param_protocol.fetch_all(self, s, **kw))
        for sysid, r in results.items():
            if r.ok:
                self.param_names[sysid] = frozenset(r.value)
        return results

    def param_get(self, target: Target, name: str, **kw: Any) -> dict[int, VehicleResult]:
        return self.for_each(
            target,
            lambda s: param_protocol.get(self, s, name, known=self.param_names.get(s), **kw),
        )

    def param_set(
        self, target: Target, name: str, value: float, **kw: Any
    ) -> dict[int, VehicleResult]:
        return self.for_each(
            target,
            lambda s: param_protocol.set_value(
                self, s, name, value, known=self.param_names.get(s), **kw
            ),
        )

    def param_set_many(
        self, target: Target, values: dict[str, float], **kw: Any
    ) -> dict[int, VehicleResult]:
        """Set each parameter; the result's value maps name -> per-parameter VehicleResult."""
        return self.for_each(
            target,
            lambda s: param_protocol.set_many(self, s, values, known=self.param_names.get(s), **kw),
        )

    # ---- the flock (US_FLOCK_PARAMS and the wire names in gcs.flock_protocol) ----------------
    def flock_start(
        self, target: Target, goal_ned_m: Sequence[float] | None = None
    ) -> dict[int, VehicleResult]:
        """FLOCK on every target (each vehicle checks it may: armed, airborne, position, fresh
        neighbour data); with a goal, then the goal for those that entered it."""
        results = self.set_mode(target, "FLOCK")
        if goal_ned_m is None:
            return results
        flocking = [i for i, r in results.items() if r.ok]
        if not flocking:
            return results
        return {**results, **self.flock_goal(flocking, goal_ned_m, wait_mode_s=self.timeout_s * 3)}

    def flock_stop(self, target: Target) -> dict[int, VehicleResult]:
        """Leave FLOCK: every target holds where it is."""
        return self.set_mode(target, "HOLD")

    def flock_goal(
        self, target: Target, goal_ned_m: Sequence[float], wait_mode_s: float = 0.0
    ) -> dict[int, VehicleResult]:
        """Move the flock's goal (DO_REPOSITION) on every target that flies FLOCK: one point for
        all, a reference rather than a place each flies to, so no keep-out check. A target not in
        FLOCK (waited for up to wait_mode_s) is refused: it would fly there itself."""
        ids = self.resolve_targets(target)
        if wait_mode_s > 0.0:
            self.wait_until(ids, lambda st: st.mode_name == "FLOCK", wait_mode_s)
        states = self.states()
        not_flocking = {
            i: VehicleResult(i, False, "REFUSED", 0, 0.0, "not in FLOCK: it would fly there itself")
            for i in ids
            if i not in states or states[i].mode_name != "FLOCK"
        }
        ready = [i for i in ids if i not in not_flocking]
        moved = self.goto(ready, goal_ned_m, force=True) if ready else {}
        return dict(sorted({**not_flocking, **moved}.items()))

    def flock_offset(
        self,
        offsets_ned_m: Mapping[int, Sequence[float]],
        *,
        reference: str = "centroid",
        leader_sysid: int = 0,
        yaw_policy: str = "hold",
        yaw_deg: float = 0.0,
        force: bool = False,
        **kw: Any,
    ) -> dict[int, VehicleResult]:
        """MAV_CMD_US_FLOCK_OFFSET, each vehicle its own offset from the reference (arena NED, m;
        reference, yaw_policy: names in gcs.flock_protocol). Offsets closer to each other than the
        keep-out are refused unless forced (nothing is sent then)."""
        if reference not in flock_protocol.REFERENCES:
            names = " or ".join(flock_protocol.REFERENCES)
            raise ValueError(f"reference {reference!r}: use {names}")
        if yaw_policy not in flock_protocol.YAW_POLICIES:
            names = ", ".join(flock_protocol.YAW_POLICIES)
            raise ValueError(f"yaw policy {yaw_policy!r}: use one of {names}")
        for sysid, off in offsets_ned_m.items():
            if len(off) != 3 or not all(math.isfinite(float(v)) for v in off):
                raise ValueError(f"offset {tuple(off)} for vehicle {sysid} must be three numbers")
        points = {i: [tuple(float(v) for v in o)] for i, o in offsets_ned_m.items()}
        refused = self._refuse_conflicts(points, force, "flock offset")
        if refused:
            return refused
        ref = flock_protocol.REFERENCES[reference]
        leader = float(leader_sysid) if ref == mavlink.US_FLOCK_REFERENCE_LEADER else 0.0
        policy = float(flock_protocol.YAW_POLICIES[yaw_policy])
        command = mavlink.MAV_CMD_US_FLOCK_OFFSET

        def one(sysid: int) -> VehicleResult:
            n, e, d = (float(v) for v in offsets_ned_m[sysid])
            params = (float(ref), leader, policy, float(yaw_deg), n, e, d)

            def build(s: int, confirmation: int) -> Any:
                compid = self.autopilot_compid(s)
                return self._packer.command_long_encode(s, compid, command, confirmation, *params)

            return self._command(sysid, command, build, kw.get("timeout_s"), kw.get("retries"))

        return self.for_each(sorted(offsets_ned_m), one)

    def flock_params_get(self, target: Target, **kw: Any) -> dict[int, VehicleResult]:
        return self.for_each(target, lambda s: flock_protocol.get_params(self, s, **kw))

    def flock_params_set(
        self, target: Target, values: dict[str, float], **kw: Any
    ) -> dict[int, VehicleResult]:
        return self.for_each(target, lambda s: flock_protocol.set_params(self, s, values, **kw))


def _seven(params: Sequence[float]) -> list[float]:
    if len(params) > 7:
        raise ValueError(f"a command has 7 parameters, got {len(params)}")
    return [float(p) for p in params] + [0.0] * (7 - len(params))
