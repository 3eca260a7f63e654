"""Start a SITL world with N autopilot processes, and stop every process cleanly.

Ports (per vehicle with system id i): HAL on UDP 4560+i (the world sends sensor frames there, as
PX4's simulator port), the vehicle's MAVLink socket on 18570+i. Every vehicle sends its MAVLink to
the ground-station ports (default 14550 for QGC / MAVProxy / our GCS, 14540 for MAVSDK), through
the GCS-link fault proxy (sitl/gcs_link.py) when the scenario's [gcs_link] or gcs_outage events
make that vehicle's link faulty.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

from sitl.gcs_link import GcsLinkProxy
from sitl.lockstep import Lockstep, UdpLockstep
from sitl.mocap.client import natnet_feed
from sitl.ports import (
    DEFAULT_GCS_PORTS,
    GCS_PORT,
    HAL_PORT_BASE,
    MAVLINK_PORT_BASE,
    MAVSDK_PORT,
)
from sitl.runner import RunResult, run_lockstep
from sitl.scenario import Scenario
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


class AutopilotExited(RuntimeError):
    pass


class Sitl:
    """The world plus one autopilot process per vehicle. Use as a context manager."""

    def __init__(self, config: SitlConfig) -> None:
        self.config = config
        ids = [v.sysid for v in config.scenario.vehicles]
        self.hal_ports = {i: config.hal_port_base + i for i in ids}
        self.mavlink_ports = {i: config.mavlink_port_base + i for i in ids}
        self.processes: dict[int, subprocess.Popen[bytes]] = {}
        self.world: World | None = None
        self.gcs_proxy: GcsLinkProxy | None = None
        self.firmware: Lockstep | None = None  # the serial path: scenario hal.link "firmware"
        self._stop_reason = ""

    def describe(self) -> str:
        ports = self.config.gcs_ports
        gcs = ports[0] if ports else GCS_PORT
        mavsdk = ports[1] if len(ports) > 1 else MAVSDK_PORT
        lines = [
            f"SITL: {len(self.hal_ports)} vehicle(s), system ids "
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
        log_dir = self.config.log_dir
        faults = self.config.scenario.gcs_link_faults()
        if faults:
            self.gcs_proxy = GcsLinkProxy(
                faults,
                self.config.gcs_ports,
                {i: self.mavlink_ports[i] for i in faults},
                self.config.scenario.seed,
                lambda: self.world.t_us * 1e-6 if self.world is not None else 0.0,
            ).start()
        scenario = self.config.scenario
        hal = {i: f"udp:127.0.0.1:{p}" for i, p in self.hal_ports.items()}
        if scenario.hal_link == "firmware":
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
            gcs = [("127.0.0.1", port) for port in self.config.gcs_ports]
            if self.gcs_proxy is not None and sysid in faults:
                gcs = self.gcs_proxy.gcs_targets(sysid)
            for host, port in gcs:
                cmd += ["--gcs", f"{host}:{port}"]
            if log_dir is not None:
                cmd += ["--log-dir", str(log_dir / f"vehicle{sysid}")]
            spec = next(v for v in self.config.scenario.vehicles if v.sysid == sysid)
            controller = spec.controller or self.config.controller
            if controller is not None:
                cmd += ["--controller", str(controller), "--airframe", spec.airframe]
            cmd += list(self.config.autopilot_args)
            self.processes[sysid] = subprocess.Popen(cmd, start_new_session=True)
        self.world = World(scenario, log_dir, mocap_feed=natnet_feed(scenario))

    def _dead(self) -> list[int]:
        return [i for i, p in self.processes.items() if p.poll() is not None]

    def run(self) -> RunResult:
        assert self.world is not None, "start() first"
        link = self.firmware or UdpLockstep(self.hal_ports, self.mavlink_ports)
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
            )
        finally:
            link.close()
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
        if self.gcs_proxy is not None:
            self.gcs_proxy.close()
        if self.world is not None:
            self.world.close(reason or self._stop_reason or "stopped")
            close_feed = getattr(self.world.relay.source, "close", None)
            if close_feed is not None:
                close_feed()

    def __enter__(self) -> Sitl:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop(repr(exc[1]) if exc[1] else "")
