"""A second SITL on ports that a running one holds refuses to start, naming the port, and the
first one flies on undisturbed (the lockstep HAL used to share its port through SO_REUSEADDR, and
two worlds then took each other's frames until one died)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ultraswarm.sitl_process import free_port_block, free_udp_port

pytestmark = pytest.mark.sitl

SIM_S = 6.0


def _sitl(hal_base: int, mavlink_base: int, log_dir: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "ultraswarm",
        "sitl",
        "--vehicles",
        "1",
        "--speed",
        "2",
        "--duration",
        str(SIM_S),
        "--gcs-port",
        str(free_udp_port()),
        "--hal-port-base",
        str(hal_base),
        "--mavlink-port-base",
        str(mavlink_base),
        "--log-dir",
        str(log_dir),
    ]


def _bound(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
        return False


def test_a_second_sitl_on_busy_ports_refuses_and_the_first_completes(tmp_path: Path) -> None:
    hal_base, mavlink_base = free_port_block(1), free_port_block(1)
    first = subprocess.Popen(
        _sitl(hal_base, mavlink_base, tmp_path / "first"),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60.0
        while not _bound(hal_base + 1) and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.05)  # until the first SITL's autopilot holds its HAL port
        assert first.poll() is None, first.communicate()[0]
        t0 = time.monotonic()
        second = subprocess.run(
            _sitl(hal_base, mavlink_base, tmp_path / "second"),
            capture_output=True,
            text=True,
            timeout=30,
        )
        took_s = time.monotonic() - t0
        assert second.returncode != 0
        assert took_s < 5.0, f"the second SITL took {took_s:.1f} s to refuse"
        assert f"HAL port {hal_base + 1}" in second.stderr, second.stderr
        out, _ = first.communicate(timeout=120)
        assert first.returncode == 0, out
        assert f"SITL stopped after {SIM_S:.1f} s sim" in out, out
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
