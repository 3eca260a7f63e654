"""Start a SITL world with N autopilots, and stop every one cleanly.

Ports (per vehicle with system id i): HAL on UDP 4560+i (the world sends sensor frames there, as
PX4's simulator port), the vehicle's MAVLink socket on 18570+i. Every vehicle sends its MAVLink to
the ground-station ports (default 14550 for QGC / MAVProxy / our GCS, 14540 for MAVSDK), through
the GCS-link fault proxy (sitl/gcs_link.py) when the scenario's [gcs_link] or gcs_outage events
make that vehicle's link faulty.

Process mode (the default) starts one autopilot process per vehicle. In-process mode
(`in_process=True`) runs every vehicle's autopilot in this process through the vehicle step API,
each with its own MAVLink socket on the same port and its own flight log, exactly as its process
would (autopilot.runtime.VehicleShell), and the HAL frames carried as the HAL link would carry
them, so a seeded flight is the same in both modes. A reboot request restarts the vehicle in
place; a shutdown request ends the run as a process exiting does. The firmware serial path needs
autopilot processes (in-process mode refuses it).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

from autopilot.hal import ActuatorFrame, SensorFrame
from autopilot.runtime import VehicleShell
from autopilot.vehicle import VehicleConfig
from dialect import signing_timestamp_10us
from sitl.gcs_link import GcsLinkProxy
from sitl.lockstep import LOOPBACK, InProcessLockstep, Lockstep, UdpLockstep
from sitl.mocap.client import natnet_feed
from sitl.parent_death import die_with_parent
from sitl.ports import (
    DEFAULT_GCS_PORTS,
    GCS_PORT,
    HAL_PORT_BASE,
    MAVLINK_PORT_BASE,
    MAVSDK_PORT,
    check_ports_free,
)
from sitl.runner import RunResult, run_lockstep
from sitl.scenario import ARENA_HEIGHT_M, ARENA_RADIUS_M, Scenario, VehicleSpec
from sitl.truth_telemetry import TruthTelemetry
from sitl.world import World


@dataclass
class SitlConfig:
    scenario: Scenario
    gcs_ports: Sequence[int] = DEFAULT_GCS_PORTS
    speed: float | None = 1.0  # sim seconds per wall second; None: as fast as possible
    log_dir: Path | None = None
    hal_port_base: int = HAL_PORT_BASE
    mavlink_port_base: int = MAVLINK_PORT_BASE
    autopilot_args: Sequence[str] = field(default_factory=tuple)
    until_s: float | None = None
    controller: Path | None = None  # every vehicle's controller file, unless its spec names one
    in_process: bool = False


def airframe_params(airframe: str) -> tuple[tuple[str, float], ...]:
    """The parameters that make an autopilot fly a SITL airframe model: its mixer (CA_AIRFRAME)
    and the baseline controller's gain set for it."""
    from autopilot.control.mixers import airframe_defaults

    return airframe_defaults(airframe)


def vehicle_params(scenario: Scenario, spec: VehicleSpec) -> tuple[tuple[str, float], ...]:
    """What a vehicle of the scenario starts with: its airframe's parameters, and the fence of a
    flying volume other than the arena's (an outdoor field)."""
    arena = (scenario.arena_radius_m, scenario.arena_height_m)
    fence = () if arena == (ARENA_RADIUS_M, ARENA_HEIGHT_M) else (
        ("GF_RADIUS", arena[0]), ("GF_MAX_ALT", arena[1]),
    )  # fmt: skip
    return (*airframe_params(spec.airframe), *fence)


def _controller_of(spec: VehicleSpec, every: Path | None) -> Path | None:
    """A vehicle's controller file: its scenario entry's own, else the one for every vehicle."""
    return Path(spec.controller) if spec.controller else every


class AutopilotExited(RuntimeError):
    pass


class InProcessAutopilot:
    """One vehicle's autopilot run in the world's process, as its process would run it: GCS
    datagrams drained before each step, the step recorded, its MAVLink sent after. What the
    lockstep sends it (the relay's messages) arrives as datagrams from relay_addr would."""

    def __init__(self, shell: VehicleShell, relay_addr: tuple[str, int]) -> None:
        self.shell = shell
        self.relay_addr = relay_addr

    def receive_mavlink(self, data: bytes, peer: object) -> None:
        self.shell.mavlink.receive(data, self.relay_addr)

    def step(self, frame: SensorFrame) -> ActuatorFrame:
        shell = self.shell
        shell.mavlink.drain()
        act = shell.step(frame)
        shell.mavlink.flush()
        request = shell.vehicle.reboot_requested
        if request == 1:
            shell.restart()
        elif request == 2:
            raise AutopilotExited(f"autopilot {shell.vehicle_config.sysid} shut down (requested)")
        return act


class TruthSender:
    """The world's HIL_STATE_QUATERNION (sitl/truth_telemetry.py) to every GCS port, from its own
    socket: ground truth for ground stations that never passes through an autopilot, nor through
    the GCS-link fault proxy (it is the simulator's, not the vehicle's radio)."""

    def __init__(self, config: SitlConfig, sysids: Sequence[int]) -> None:
        from autopilot.cli import build_parser

        origin = build_parser().parse_known_args(["--sysid", "1", *config.autopilot_args])[0].origin
        self.telemetry = TruthTelemetry(origin, sysids)
        self.targets = [("127.0.0.1", port) for port in config.gcs_ports]
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))

    def send(self, world: World) -> None:
        if not self.telemetry.due(world.t_us):
            return  # between the grid's instants: no truths to build
        for packet in self.telemetry.packets(world.t_us, world.truths()):
            for target in self.targets:
                with contextlib.suppress(OSError):  # no GCS there yet: truth is for who listens
                    self.sock.sendto(packet, target)

    def close(self) -> None:
        self.sock.close()


class Sitl:
    """The world plus one autopilot per vehicle (a process each, or in this process). Use as a
    context manager."""

    def __init__(self, config: SitlConfig) -> None:
        self.config = config
        ids = [v.sysid for v in config.scenario.vehicles]
        self.hal_ports = {i: config.hal_port_base + i for i in ids}
        self.mavlink_ports = {i: config.mavlink_port_base + i for i in ids}
        self.processes: dict[int, subprocess.Popen[bytes]] = {}
        self.shells: dict[int, VehicleShell] = {}
        # In-process: the relay's socket, as the process mode's lockstep has one (what vehicles
        # send back to the relay lands there, unread).
        self._relay: socket.socket | None = None
        self.world: World | None = None
        self.gcs_proxy: GcsLinkProxy | None = None
        self.firmware: Lockstep | None = None  # the serial path: scenario hal.link "firmware"
        self._stop_reason = ""

    def describe(self) -> str:
        ports = self.config.gcs_ports
        gcs = ports[0] if ports else GCS_PORT
        mavsdk = ports[1] if len(ports) > 1 else MAVSDK_PORT
        mode = " (autopilots in-process)" if self.config.in_process else ""
        lines = [
            f"SITL{mode}: {len(self.hal_ports)} vehicle(s), system ids "
            f"{', '.join(str(i) for i in self.hal_ports)}; every vehicle sends to UDP "
            f"{', '.join(str(p) for p in ports)}",
            f"  our GCS:   ultraswarm gcs --connect udpin:0.0.0.0:{gcs}",
            f"  MAVProxy:  mavproxy.py --master=udpin:0.0.0.0:{gcs}",
            f"  MAVSDK:    Mavsdk(...).add_any_connection('udpin://0.0.0.0:{mavsdk}')  (v4)",
            f"  QGC:       listens on UDP {gcs}" + (" by default" if gcs == GCS_PORT else ""),
        ]
        if self.config.log_dir:
            lines.append(f"  logs:      {self.config.log_dir}")
        return "\n".join(lines)

    def start(self) -> None:
        scenario = self.config.scenario
        if self.config.in_process and scenario.hal_link == "firmware":
            raise ValueError(
                "in-process SITL steps each vehicle directly; the firmware serial path "
                '([hal] link = "firmware") needs autopilot processes'
            )
        check_ports_free(self._ports_to_bind())
        faults = scenario.gcs_link_faults()
        if faults:
            self.gcs_proxy = GcsLinkProxy(
                faults,
                self.config.gcs_ports,
                {i: self.mavlink_ports[i] for i in faults},
                scenario.seed,
                lambda: self.world.t_us * 1e-6 if self.world is not None else 0.0,
            ).start()
        if self.config.in_process:
            self._start_in_process()
        else:
            self._start_processes()
        self.world = World(scenario, self.config.log_dir, mocap_feed=natnet_feed(scenario))

    def _ports_to_bind(self) -> dict[str, tuple[str, int]]:
        """The ports the autopilots will bind, as check_ports_free takes them: each vehicle's
        MAVLink port, and its HAL port where the HAL is UDP to an autopilot process."""
        ports = {}
        if not self.config.in_process and self.config.scenario.hal_link == "udp":
            ports = {f"vehicle {i}: HAL port": (LOOPBACK, p) for i, p in self.hal_ports.items()}
        mavlink = self.mavlink_ports.items()
        return ports | {f"vehicle {i}: MAVLink port": ("0.0.0.0", p) for i, p in mavlink}

    def _gcs_targets(self, sysid: int) -> list[tuple[str, int]]:
        """Where vehicle sysid sends its MAVLink: the GCS ports, or its fault proxy's."""
        if self.gcs_proxy is not None and (proxied := self.gcs_proxy.gcs_targets(sysid)):
            return proxied
        return [("127.0.0.1", port) for port in self.config.gcs_ports]

    def _start_in_process(self) -> None:
        self._relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._relay.bind(("127.0.0.1", 0))
        log_dir = self.config.log_dir
        # The shell's wall clock as the signing floor, as the autopilot process takes it.
        signing_floor_10us = signing_timestamp_10us(time.time())
        try:
            for spec in self.config.scenario.vehicles:
                sysid = spec.sysid
                port = self.mavlink_ports[sysid]
                config = VehicleConfig(
                    sysid,
                    params=vehicle_params(self.config.scenario, spec),
                    signing_floor_10us=signing_floor_10us,
                    controller_path=_controller_of(spec, self.config.controller),
                )
                try:
                    self.shells[sysid] = VehicleShell(
                        config,
                        mavlink_host="0.0.0.0",
                        mavlink_port=port,
                        gcs=self._gcs_targets(sysid),
                        trusted_hosts=frozenset({"127.0.0.1"}),
                        log_dir=None if log_dir is None else log_dir / f"vehicle{sysid}",
                    )
                except OSError as exc:
                    raise OSError(f"vehicle {sysid}: MAVLink port {port}: {exc.strerror}") from None
        except BaseException:
            self._close_shells()
            raise

    def _close_shells(self) -> None:
        for shell in self.shells.values():
            shell.close()
        self.shells.clear()
        if self._relay is not None:
            self._relay.close()
            self._relay = None

    def _start_processes(self) -> None:
        log_dir = self.config.log_dir
        specs = {v.sysid: v for v in self.config.scenario.vehicles}
        hal = {i: f"udp:127.0.0.1:{p}" for i, p in self.hal_ports.items()}
        if self.config.scenario.hal_link == "firmware":
            from sitl.firmware_link import FirmwareLockstep

            firmware = FirmwareLockstep(self.mavlink_ports)
            hal = {i: f"serial:{path}" for i, path in firmware.uart_paths.items()}
            self.firmware = firmware
        for sysid in self.hal_ports:
            cmd = [
                sys.executable,
                "-m",
                "autopilot.cli",
                "--sysid",
                str(sysid),
                "--hal",
                hal[sysid],
                "--mavlink-port",
                str(self.mavlink_ports[sysid]),
            ]
            for host, port in self._gcs_targets(sysid):
                cmd += ["--gcs", f"{host}:{port}"]
            if log_dir is not None:
                cmd += ["--log-dir", str(log_dir / f"vehicle{sysid}")]
            for name, value in vehicle_params(self.config.scenario, specs[sysid]):
                cmd += ["--param", f"{name}={value:g}"]
            spec = next(v for v in self.config.scenario.vehicles if v.sysid == sysid)
            controller = _controller_of(spec, self.config.controller)
            if controller is not None:
                cmd += ["--controller", str(controller)]
            cmd += list(self.config.autopilot_args)
            # Its own session (a terminal's Ctrl-C reaches the world only, which stops it), ended
            # with the world if the world dies without stopping it.
            self.processes[sysid] = subprocess.Popen(
                cmd, start_new_session=True, preexec_fn=die_with_parent()
            )

    def _dead(self) -> list[int]:
        return [i for i, p in self.processes.items() if p.poll() is not None]

    def link(self) -> Lockstep:
        """The lockstep to the autopilots (after start())."""
        if self.config.in_process:
            assert self._relay is not None, "start() first"
            relay = self._relay.getsockname()
            autopilots = {i: InProcessAutopilot(shell, relay) for i, shell in self.shells.items()}
            return InProcessLockstep(autopilots, wire=True)
        return self.firmware or UdpLockstep(self.hal_ports, self.mavlink_ports)

    def run(self, on_frame: Callable[[World, Lockstep], None] | None = None) -> RunResult:
        """Fly until the configured duration, a signal or an autopilot's end. on_frame(world,
        link): called after every frame (e.g. to send MAVLink through the link, which delivers
        it before the next frame in either mode)."""
        assert self.world is not None, "start() first"
        link = self.link()
        truth = TruthSender(self.config, list(self.hal_ports))

        def each_frame(world: World) -> None:
            truth.send(world)
            if on_frame is not None:
                on_frame(world, link)

        stop = {"signal": 0}

        def on_signal(signum: int, _frame: FrameType | None) -> None:
            stop["signal"] = signum

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        until = self.config.until_s
        try:

            def should_stop(world: World) -> bool:
                if stop["signal"]:
                    self._stop_reason = f"signal {signal.Signals(stop['signal']).name}"
                    return True
                if world.frame % 50 == 0 and (dead := self._dead()):
                    codes = {i: self.processes[i].returncode for i in dead}
                    raise AutopilotExited(f"autopilot process(es) exited: {codes}")
                return False

            return run_lockstep(
                self.world,
                link,
                until_t_us=None if until is None else int(until * 1e6),
                speed=self.config.speed,
                should_stop=should_stop,
                on_frame=each_frame,
            )
        finally:
            truth.close()
            if link is not self.firmware:
                link.close()  # the boards outlive the run: stop() closes them after the autopilots
            for s, handler in old.items():
                signal.signal(s, handler)

    def stop(self, reason: str = "") -> None:
        for p in self.processes.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.processes.values():
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        if self.firmware is not None:
            self.firmware.close()  # after the autopilots: unplugged first, each would say "lost"
            self.firmware = None
        self._close_shells()
        if self.gcs_proxy is not None:
            self.gcs_proxy.close()
        if self.world is not None:
            self.world.close(reason or self._stop_reason or "stopped")
            close_feed = getattr(self.world.mocap_source, "close", None)
            if close_feed is not None:
                close_feed()

    def __enter__(self) -> Sitl:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop(repr(exc[1]) if exc[1] else "")
