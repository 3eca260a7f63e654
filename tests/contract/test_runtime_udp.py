"""The autopilot process over real loopback sockets: a fake HAL (the simulator's side of the
lockstep) and a ground-station socket talk to `python -m autopilot.cli`."""

from __future__ import annotations

import math
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dialect
from autopilot.hal.codec import decode_actuator_frame, encode_sensor_frame
from autopilot.hal.frames import SensorFrame
from dialect import mavlink
from flightcore.constants import STANDARD_GRAVITY_MPS2
from tests.contract.harness import FRAME_US, MAG_NED_GAUSS, REST_POS_NED_M

pytestmark = pytest.mark.contract

SYSID = 7
REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeSimulator:
    """The world's side: sensor frames to the HAL port, relay mocap to the MAVLink port before
    each frame, waits (wall-clock guard) for the answer with the same time_usec."""

    def __init__(self, hal_port: int, mavlink_port: int) -> None:
        self.hal_addr = ("127.0.0.1", hal_port)
        self.mav_addr = ("127.0.0.1", mavlink_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.relay_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.relay_sock.bind(("127.0.0.1", 0))
        self.hal = dialect.codec(SYSID, mavlink.MAV_COMP_ID_PERIPHERAL)
        self.relay = dialect.codec(251, 1)
        self.parser = dialect.codec(0, 0)
        self.rng = np.random.default_rng(11)
        self.t_us = 0
        self.frame = 0
        self.answers = []

    def step(self, timeout_s: float) -> None:
        self.t_us += FRAME_US
        self.frame += 1
        if self.frame % 4 == 0:
            pos = REST_POS_NED_M + self.rng.normal(0, 0.001, 3)
            msg = self.relay.att_pos_mocap_encode(self.t_us, [1, 0, 0, 0], *pos)
            self.relay_sock.sendto(msg.pack(self.relay), self.mav_addr)
        frame = SensorFrame(
            self.t_us,
            self.frame,
            self.rng.normal(0, 0.002, 3),
            np.array([0, 0, -STANDARD_GRAVITY_MPS2]) + self.rng.normal(0, 0.02, 3),
            mag_frd_gauss=MAG_NED_GAUSS if self.frame % 4 == 0 else None,
            sonar_range_m=0.06 if self.frame % 40 == 0 else None,
            battery_voltage_v=11.8,
            battery_current_a=0.3,
        )
        wire = encode_sensor_frame(self.hal, frame)
        self.sock.sendto(wire, self.hal_addr)
        start = last = time.monotonic()
        while True:
            now = time.monotonic()
            if now - start > timeout_s:
                raise TimeoutError(f"no answer to HAL frame {self.frame}")
            if now - last > 0.25:  # the autopilot may still be starting: resend, like the world
                self.sock.sendto(wire, self.hal_addr)
                last = now
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            if not ready:
                continue
            data, _ = self.sock.recvfrom(4096)
            for msg in self.parser.parse_buffer(data) or []:
                if msg.get_type() == "HIL_ACTUATOR_CONTROLS" and msg.time_usec == self.t_us:
                    self.answers.append(decode_actuator_frame(msg))
                    return

    def run_s(self, seconds: float, timeout_s: float = 5.0) -> None:
        for _ in range(round(seconds * 1e6 / FRAME_US)):
            self.step(timeout_s)

    def close(self) -> None:
        self.sock.close()
        self.relay_sock.close()


class GcsSocket:
    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = dialect.codec(245, 190)
        self.rx = dialect.codec(245, 190)

    def send(self, msg, addr) -> None:
        self.sock.sendto(msg.pack(self.mav), addr)

    def read(self) -> list:
        out = []
        while select.select([self.sock], [], [], 0)[0]:
            data, _ = self.sock.recvfrom(65535)
            out.extend(self.rx.parse_buffer(data) or [])
        return out

    def wait_for(self, kind: str, timeout_s: float = 5.0, pred=lambda m: True):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            select.select([self.sock], [], [], 0.05)
            for m in self.read():
                if m.get_type() == kind and pred(m):
                    return m
        raise TimeoutError(f"no {kind} within {timeout_s} s")


def start_autopilot(
    tmp_path: Path, hal_port: int, mav_port: int, gcs_port: int, *extra: str
) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "autopilot.cli",
        "--sysid",
        str(SYSID),
        "--hal",
        f"udp:127.0.0.1:{hal_port}",
        "--mavlink-port",
        str(mav_port),
        "--mavlink-host",
        "127.0.0.1",
        "--gcs",
        f"127.0.0.1:{gcs_port}",
        "--params",
        str(tmp_path / "v.params"),
        "--log-dir",
        str(tmp_path / "logs"),
        *extra,
    ]
    return subprocess.Popen(cmd, cwd=REPO, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen) -> tuple[int, str]:
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"autopilot did not stop on SIGTERM:\n{err}") from None
    return proc.returncode, err


def test_process_round_trip(tmp_path) -> None:
    hal_port, mav_port = free_port(), free_port()
    gcs = GcsSocket()
    proc = start_autopilot(tmp_path, hal_port, mav_port, gcs.port)
    sim = FakeSimulator(hal_port, mav_port)
    try:
        sim.step(timeout_s=30.0)  # startup: imports and the estimator
        sim.run_s(2.5)
        assert [a.t_us for a in sim.answers[-3:]] == [
            sim.t_us - 2 * FRAME_US,
            sim.t_us - FRAME_US,
            sim.t_us,
        ]
        hb = gcs.wait_for("HEARTBEAT")
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (SYSID, 1)
        assert hb.type == mavlink.MAV_TYPE_COAXIAL
        gcs.read()
        # The GCS talks to the MAVLink port; replies come back to it without a HAL frame.
        addr = ("127.0.0.1", mav_port)
        gcs.send(gcs.mav.param_set_encode(SYSID, 1, b"MIS_TAKEOFF_ALT", 2.0, 9), addr)
        v = gcs.wait_for("PARAM_VALUE")
        assert v.param_value == pytest.approx(2.0)
        assert "MIS_TAKEOFF_ALT" in (tmp_path / "v.params").read_text()
        gcs.send(
            gcs.mav.command_long_encode(
                SYSID, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            ),
            addr,
        )
        ack = gcs.wait_for("COMMAND_ACK")
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, gcs.read()
        sim.run_s(0.5)
        assert sim.answers[-1].armed
        gcs.send(
            gcs.mav.command_long_encode(
                SYSID, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0
            ),
            addr,
        )
        assert gcs.wait_for("COMMAND_ACK").result == mavlink.MAV_RESULT_ACCEPTED
        sim.run_s(0.1)
        assert not sim.answers[-1].armed
        # A resent frame (the world's startup resend) gets the same answer, no second step.
        sim.sock.sendto(
            encode_sensor_frame(
                sim.hal,
                SensorFrame(
                    sim.t_us, sim.frame, np.zeros(3), np.array([0, 0, -STANDARD_GRAVITY_MPS2])
                ),
            ),
            sim.hal_addr,
        )
        select.select([sim.sock], [], [], 2.0)
        data, _ = sim.sock.recvfrom(4096)
        (again,) = sim.parser.parse_buffer(data)
        assert again.time_usec == sim.t_us
    finally:
        code, err = stop(proc)
        sim.close()
    assert code == 0, err
    assert "stopped by SIGTERM" in err
    logs = list((tmp_path / "logs").glob("*"))
    assert len(logs) == 1 and logs[0].stat().st_size > 0, err  # one flight: armed to disarmed


def test_silent_hal_is_reported_and_sigterm_is_clean(tmp_path) -> None:
    proc = start_autopilot(
        tmp_path, free_port(), free_port(), free_port(), "--hal-silence-s", "0.5"
    )
    deadline = time.monotonic() + 30.0
    lines = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        lines.append(line)
        if "no HAL frames" in line:
            break
        if not line and proc.poll() is not None:
            break
    code, err = stop(proc)
    assert any("no HAL frames" in ln for ln in lines), "".join(lines) + err
    assert code == 0


def test_bad_arguments_are_clear_errors(tmp_path) -> None:
    from autopilot.cli import build_parser, main

    with pytest.raises(SystemExit):
        build_parser().parse_args(["--sysid", "255"])
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--sysid", "1", "--origin", "91,0,0"])
    assert main(["--sysid", "3", "--hal", "tcp:1.2.3.4"]) == 2
    args = build_parser().parse_args(["--sysid", "3", "--gcs", "10.0.0.2:14550"])
    assert args.gcs == [("10.0.0.2", 14550)] and math.isclose(args.origin.lat_deg, 47.3769)


def test_reboot_restarts_the_process_and_it_answers_again(tmp_path) -> None:
    hal_port, mav_port = free_port(), free_port()
    gcs = GcsSocket()
    proc = start_autopilot(tmp_path, hal_port, mav_port, gcs.port)
    sim = FakeSimulator(hal_port, mav_port)
    try:
        sim.step(timeout_s=30.0)
        sim.run_s(0.5)
        gcs.send(
            gcs.mav.command_long_encode(
                SYSID, 1, mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0
            ),
            ("127.0.0.1", mav_port),
        )
        assert gcs.wait_for("COMMAND_ACK").result == mavlink.MAV_RESULT_ACCEPTED
        # The same process (pid) comes back with a fresh vehicle: its clock restarts, so the
        # simulator starts its time again too, as after a real MCU reset.
        sim.t_us, sim.frame = 0, 0
        sim.step(timeout_s=30.0)
        sim.run_s(1.2)
        hb = gcs.wait_for("HEARTBEAT", timeout_s=10.0)
        assert hb.get_srcSystem() == SYSID and proc.poll() is None
    finally:
        code, err = stop(proc)
        sim.close()
    assert code == 0, err
    assert "reboot requested" in err
