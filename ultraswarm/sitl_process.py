"""Start `ultraswarm sitl` as a real process tree (regression runs, the demo, the tests).

Each run gets its own UDP ports (so runs never meet a leftover process) and its own log
directory; the process tree is stopped with SIGTERM, and SIGKILL if it does not go.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_port_block(count: int) -> int:
    """A base port B with B+1 .. B+count all free (checked by binding them)."""
    for _ in range(50):
        base = free_udp_port()
        if base + count > 65000:
            continue
        socks = []
        try:
            for i in range(1, count + 1):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + i))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free block of UDP ports")


@dataclass
class SitlProcess:
    process: subprocess.Popen[str]
    gcs_port: int
    mavsdk_port: int
    log_dir: Path

    def output(self) -> str:
        return (self.log_dir / "sitl.out").read_text()


@contextmanager
def running_sitl(
    tmp_path: Path,
    *,
    scenario: str = "hover",
    vehicles: int | None = None,
    speed: str = "1",
    extra: list[str] | None = None,
    gcs_port: int | None = None,
) -> Iterator[SitlProcess]:
    """gcs_port: a port the caller's ground station has already bound (no race with other
    processes for it); None picks a free one for a GCS that binds later."""
    gcs_port = gcs_port or free_udp_port()
    mavsdk_port = free_udp_port()
    n = vehicles or 3
    log_dir = tmp_path / "sitl"
    log_dir.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        "-m",
        "ultraswarm",
        "sitl",
        "--scenario",
        scenario,
        "--speed",
        speed,
        "--gcs-port",
        str(gcs_port),
        "--gcs-port",
        str(mavsdk_port),
        "--hal-port-base",
        str(free_port_block(n)),
        "--mavlink-port-base",
        str(free_port_block(n)),
        "--log-dir",
        str(log_dir),
    ]
    if vehicles is not None:
        cmd += ["--vehicles", str(vehicles)]
    cmd += extra or []
    out = (log_dir / "sitl.out").open("w")
    proc = subprocess.Popen(
        cmd, stdout=out, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        yield SitlProcess(proc, gcs_port, mavsdk_port, log_dir)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        out.close()
