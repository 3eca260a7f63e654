"""The autopilot process: sockets, the wall-clock guard and signals around the pure Vehicle.

Loop: wait on the HAL and the MAVLink socket. MAVLink datagrams are handed to the vehicle as they
come; when HAL frames arrive, the MAVLink socket is drained first (in SITL the world sends the
relay's mocap for time t just before the HAL frame of t, so a run is deterministic), then the
vehicle steps and the actuator answer goes back at once. Outgoing MAVLink goes to the configured
ground stations and to every peer that sent us something (signed, once a key is set).
The wall clock is read here only: to say "no HAL frames for N s" when the simulator or MCU is
silent, and once at start as the floor of the signing timestamp. SIGTERM / SIGINT end the loop
cleanly; an accepted reboot re-executes the process.

The shell owns what touches the outside: the HAL link and a `VehicleShell` (the vehicle's MAVLink
socket and its flight-log recorder, fed what the vehicle did each step, `Vehicle.last_step`),
which the SITL world also uses for vehicles it runs in-process.
"""

from __future__ import annotations

import logging
import os
import select
import signal
import socket
import sys
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, cast

from autopilot.flightlog import FlightRecorder
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.vehicle import DEFAULT_ORIGIN, Vehicle, VehicleConfig
from dialect import signing_timestamp_10us
from flightcore.geodesy import GeodeticOrigin

log = logging.getLogger("autopilot")

RECV_BYTES = 65535
POLL_S = 0.5


class HalLink(Protocol):
    def fileno(self) -> int: ...
    def read_frames(self) -> list[SensorFrame]: ...
    def send(self, act: ActuatorFrame) -> None: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class RuntimeConfig:
    """hal: 'udp:HOST:PORT' or 'serial:/dev/X[:baud]'. gcs: where all MAVLink goes (HOST, PORT).
    trusted_hosts: peers on these hosts may set signing keys. hal_silence_s: warn after this long
    without a HAL frame (wall clock). params: (name, value) set at start (VehicleConfig)."""

    sysid: int
    hal: str
    mavlink_host: str = "0.0.0.0"
    mavlink_port: int | None = None
    gcs: tuple[tuple[str, int], ...] = (("127.0.0.1", 14550), ("127.0.0.1", 14540))
    params_path: Path | None = None
    log_dir: Path | None = None
    origin: GeodeticOrigin = DEFAULT_ORIGIN
    trusted_hosts: frozenset[str] = field(default_factory=lambda: frozenset({"127.0.0.1"}))
    hal_silence_s: float = 5.0
    params: tuple[tuple[str, float], ...] = ()
    controller_path: Path | None = None  # an evolved controller file (VehicleConfig)

    @property
    def port(self) -> int:
        return self.mavlink_port if self.mavlink_port is not None else 18570 + self.sysid


def open_hal(spec: str, sysid: int) -> HalLink:
    """'udp:HOST:PORT' -> UdpLockstepHal bound there; 'serial:DEVICE[:BAUD]' -> SerialHal."""
    kind, _, rest = spec.partition(":")
    if kind == "udp":
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"--hal {spec!r}: expected udp:HOST:PORT")
        from autopilot.hal.udp_lockstep import UdpLockstepHal

        return UdpLockstepHal(host, int(port), sysid)
    if kind == "serial":
        from autopilot.hal.serial_link import SerialHal, parse_serial_spec

        device, baud = parse_serial_spec(rest)
        return SerialHal(device, baud, sysid)
    raise ValueError(f"--hal {spec!r}: expected udp:HOST:PORT or serial:/dev/X[:baud]")


class MavlinkSocket:
    """A vehicle's own MAVLink UDP socket: datagrams in go to the vehicle, what it sends goes to
    the configured ground stations and to every peer that sent us something (signed, once a key
    is set). `vehicle` may be replaced (an in-process reboot keeps the socket)."""

    def __init__(
        self,
        vehicle: Vehicle,
        host: str,
        port: int,
        gcs: Sequence[tuple[str, int]],
        trusted_hosts: frozenset[str],
    ) -> None:
        self.vehicle = vehicle
        self.gcs = tuple(gcs)
        self.trusted_hosts = trusted_hosts
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self._peers: dict[Hashable, None] = {}  # ordered set of peers that sent us something

    def fileno(self) -> int:
        return self.sock.fileno()

    def drain(self) -> None:
        """Hand every datagram waiting to the vehicle."""
        while True:
            try:
                data, addr = self.sock.recvfrom(RECV_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                continue  # an ICMP error from an earlier send to a closed port
            self.receive(data, addr)

    def receive(self, data: bytes, addr: tuple[str, int]) -> None:
        """One datagram from addr, as if it had come in on this socket."""
        self._peers.setdefault(addr, None)
        self.vehicle.receive_mavlink(data, addr, trusted=addr[0] in self.trusted_hosts)

    def flush(self) -> None:
        """Send what the vehicle queued."""
        out = self.vehicle.take_outgoing()
        if not out:
            return
        talkers = self.vehicle.endpoint.telemetry_peers()
        everyone = list(dict.fromkeys([*self.gcs, *(p for p in self._peers if p in talkers)]))
        for peer, data in out:
            targets = everyone if peer is None else [peer]
            for addr in targets:
                try:
                    self.sock.sendto(data, cast(tuple[str, int], addr))
                except OSError as exc:
                    # A GCS that is not there yet (ECONNREFUSED from loopback, unreachable net):
                    # telemetry is best effort.
                    log.debug("send to %s failed: %s", addr, exc)

    def close(self) -> None:
        self.sock.close()


def flight_recorder(log_dir: Path | None, vehicle: Vehicle) -> FlightRecorder | None:
    """One flight log per flight (arming to disarming) under log_dir; None without a log_dir."""
    if log_dir is None:
        return None
    origin = vehicle.config.origin
    return FlightRecorder(
        log_dir,
        vehicle.config.sysid,
        meta={
            "origin": [origin.lat_deg, origin.lon_deg, origin.alt_m],
            # EKF_FORM in the parameters says what flew
            "estimator_at_start": vehicle.estimator.implementation,
        },
    )


class VehicleShell:
    """A vehicle and what its process holds around it: its own MAVLink socket and its flight-log
    recorder, which every step feeds. The process shell (Runtime) holds one; so does the SITL
    world for each vehicle it runs in-process."""

    def __init__(
        self,
        vehicle_config: VehicleConfig,
        *,
        mavlink_host: str,
        mavlink_port: int,
        gcs: Sequence[tuple[str, int]],
        trusted_hosts: frozenset[str],
        log_dir: Path | None = None,
        vehicle_factory: Callable[[VehicleConfig], Vehicle] = Vehicle,
    ) -> None:
        self.vehicle_config = vehicle_config
        self.log_dir = log_dir
        self._factory = vehicle_factory
        self.vehicle = vehicle_factory(vehicle_config)
        self.recorder = flight_recorder(log_dir, self.vehicle)
        self.mavlink = MavlinkSocket(self.vehicle, mavlink_host, mavlink_port, gcs, trusted_hosts)

    def step(self, frame: SensorFrame) -> ActuatorFrame:
        """The vehicle's step, recorded."""
        act = self.vehicle.step(frame)
        step = self.vehicle.last_step
        if self.recorder is not None and step is not None:
            self.recorder.record(step, self.vehicle.params_view)
        return act

    def restart(self) -> None:
        """A reboot in place: a fresh vehicle from the same configuration (its parameter file
        and signing key read again), a fresh recorder; the MAVLink socket stays bound."""
        self._close_vehicle()
        self.vehicle = self._factory(self.vehicle_config)
        self.recorder = flight_recorder(self.log_dir, self.vehicle)
        self.mavlink.vehicle = self.vehicle

    def _close_vehicle(self) -> None:
        self.vehicle.close()
        if self.recorder is not None:
            self.recorder.close()

    def close(self) -> None:
        self._close_vehicle()
        self.mavlink.close()


class Runtime:
    """One autopilot process. `run()` returns the exit code."""

    def __init__(
        self,
        config: RuntimeConfig,
        hal: HalLink | None = None,
        vehicle_factory: Callable[[VehicleConfig], Vehicle] = Vehicle,
    ) -> None:
        self.config = config
        self.shell = VehicleShell(
            VehicleConfig(
                config.sysid,
                config.origin,
                config.params_path,
                params=config.params,
                controller_path=config.controller_path,
                signing_floor_10us=signing_timestamp_10us(time.time()),
            ),
            mavlink_host=config.mavlink_host,
            mavlink_port=config.port,
            gcs=config.gcs,
            trusted_hosts=config.trusted_hosts,
            log_dir=config.log_dir,
            vehicle_factory=vehicle_factory,
        )
        self.vehicle = self.shell.vehicle
        self.mavlink = self.shell.mavlink
        try:
            self.hal = hal if hal is not None else open_hal(config.hal, config.sysid)
        except (OSError, ValueError):
            self.shell.close()
            raise
        self._last: ActuatorFrame | None = None
        self._stop = 0
        self._hal_rejected = 0
        self._hal_unsent = 0
        self.frames = 0

    # ------------------------------------------------------------------ HAL side
    def _on_frame(self, frame: SensorFrame) -> None:
        last = self._last
        if last is not None and frame.t_us == last.t_us:
            self.hal.send(last)  # the simulator resent a frame we answered: same answer
            return
        if last is not None and frame.t_us < last.t_us:
            log.warning(
                "HAL frame %d at %d us is older than the last; ignored", frame.frame, frame.t_us
            )
            return
        act = self.shell.step(frame)
        self.hal.send(act)
        self._last = act
        self.frames += 1

    def _report_hal_faults(self) -> None:
        rejected = getattr(self.hal, "rejected", 0)
        if rejected != self._hal_rejected:
            self._hal_rejected = rejected
            log.warning(
                "HAL input rejected (%d so far): %s",
                rejected,
                getattr(self.hal, "last_error", "") or "bad packet",
            )
        unsent = getattr(self.hal, "unsent", 0)
        if unsent != self._hal_unsent:
            self._hal_unsent = unsent
            log.warning("HAL output not taken by the board in time (%d frames so far)", unsent)

    def request_stop(self, signum: int = signal.SIGTERM) -> None:
        self._stop = signum

    def run(self) -> int:
        """Serve until SIGTERM/SIGINT (or request_stop): 0 on a clean stop, 3 when the HAL's
        device goes away (the flight log is closed either way)."""
        old = {
            s: signal.signal(s, lambda n, _f: self.request_stop(n))
            for s in (signal.SIGTERM, signal.SIGINT)
        }
        log.info(
            "autopilot %d: HAL %s, MAVLink port %d, GCS %s, estimator %s",
            self.config.sysid,
            self.config.hal,
            self.config.port,
            ", ".join(f"{h}:{p}" for h, p in self.config.gcs),
            self.vehicle.estimator.implementation,
        )
        hal_fd, mav_fd = self.hal.fileno(), self.mavlink.fileno()
        last_frame_wall = time.monotonic()
        warned_at = 0.0
        hal_lost = ""
        try:
            while not self._stop and not self.vehicle.reboot_requested:
                try:
                    ready, _, _ = select.select([hal_fd, mav_fd], [], [], POLL_S)
                except InterruptedError:
                    continue
                if hal_fd in ready:
                    try:
                        frames = self.hal.read_frames()
                    except OSError as exc:  # the board unplugged, the simulator's pty closed
                        hal_lost = str(exc) or type(exc).__name__
                        break
                    self._report_hal_faults()
                    if frames:
                        self.mavlink.drain()
                        for frame in frames:
                            self._on_frame(frame)
                        last_frame_wall = time.monotonic()
                        warned_at = 0.0
                if mav_fd in ready:
                    self.mavlink.drain()
                self.mavlink.flush()
                silent_s = time.monotonic() - last_frame_wall
                if silent_s >= self.config.hal_silence_s and silent_s - warned_at >= (
                    self.config.hal_silence_s
                ):
                    log.warning("no HAL frames for %.0f s", silent_s)
                    warned_at = silent_s
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)
            self.close()
        if hal_lost:
            log.error("HAL %s lost after %d frames: %s", self.config.hal, self.frames, hal_lost)
            return 3
        if self.vehicle.reboot_requested:
            log.info("reboot requested (%d)", self.vehicle.reboot_requested)
        else:
            log.info("stopped by %s after %d frames", signal.Signals(self._stop).name, self.frames)
        return 0

    def close(self) -> None:
        self.shell.close()
        self.hal.close()


def reexec(argv: Sequence[str]) -> None:
    """PREFLIGHT_REBOOT_SHUTDOWN 1: start this process afresh, same arguments."""
    os.execv(sys.executable, [sys.executable, "-m", "autopilot.cli", *argv])
