"""The MCU firmware: built with warnings as errors, its C tests, and its host build on a pty
against the autopilot's serial HAL (frames round-tripped, line faults, the watchdog, reconnection).
"""

from __future__ import annotations

import os
import re
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.hal.serial_link import SerialHal
from dialect import mavlink
from sitl.firmware_link import (
    FAULT_DROP_TX_BYTE,
    FAULT_FLIP_RX_BIT,
    FAULT_FLIP_TX_BIT,
    FIRMWARE_DIR,
    OUTPUT_CUT,
    OUTPUT_HOLD,
    OUTPUT_NORMAL,
    PWM,
    FirmwareBoard,
    build_firmware,
)

pytestmark = [
    pytest.mark.contract,
    pytest.mark.skipif(
        shutil.which("gcc") is None or shutil.which("make") is None,
        reason="gcc and make build the firmware",
    ),
]

FRAME_US = 10_000
HOLD_US = PWM["MCU_WATCHDOG_HOLD_US"]
CUT_US = PWM["MCU_WATCHDOG_CUT_US"]


def make(build: Path, *targets: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["make", "-C", str(FIRMWARE_DIR), f"BUILD={build}", f"PYTHON={sys.executable}", *targets],
        capture_output=True,
        text=True,
    )


def test_core_builds_with_warnings_as_errors_and_its_c_tests_pass(tmp_path: Path) -> None:
    result = make(tmp_path, "all", "check")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "-Wall -Wextra -Werror" in result.stdout
    assert "ok: 0 failure(s)" in result.stdout


@pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None,
    reason="no ARM cross-compiler (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)",
)
def test_the_same_core_builds_for_the_arm7_board(tmp_path: Path) -> None:
    result = make(tmp_path, "arm")
    assert result.returncode == 0, result.stdout + result.stderr
    image = tmp_path / "lpc2148" / "ultraswarm-mcu.bin"
    assert 4096 < image.stat().st_size < 500 * 1024  # fits the LPC2148's flash
    arch = subprocess.run(
        ["arm-none-eabi-readelf", "-A", str(tmp_path / "lpc2148" / "ultraswarm-mcu.elf")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "v4T" in arch  # ARM7TDMI


def test_headers_are_generated_from_the_dialect_and_rebuilt_when_it_changes(
    tmp_path: Path,
) -> None:
    assert make(tmp_path, "headers").returncode == 0
    header = tmp_path / "mavlink" / "ultraswarm" / "mavlink.h"
    assert make(tmp_path, "-q", "headers").returncode == 0  # up to date
    old = (FIRMWARE_DIR.parent / "dialect" / "ultraswarm.xml").stat().st_mtime - 60
    os.utime(header, (old, old))
    assert make(tmp_path, "-q", "headers").returncode == 1  # the XML is newer: regenerate
    # What the firmware checks a packet with is what the autopilot's module packs.
    text = (tmp_path / "mavlink" / "ultraswarm" / "mavlink_msg_us_hal_frame.h").read_text()
    found = re.search(r"MAVLINK_MSG_ID_US_HAL_FRAME_CRC (\d+)", text)
    assert found is not None
    crc = int(found.group(1))
    assert crc == mavlink.MAVLink_us_hal_frame_message.crc_extra
    sources = [
        p for p in FIRMWARE_DIR.rglob("*.h") if "build" not in p.relative_to(FIRMWARE_DIR).parts
    ]
    assert not [p for p in sources if p.name.startswith("mavlink")]  # no copy kept to go stale


@pytest.fixture(scope="module")
def exe() -> Path:
    return build_firmware()


@pytest.fixture
def board(exe: Path):
    b = FirmwareBoard(3, exe)
    yield b
    b.close()


def sensor_frame(k: int) -> SensorFrame:
    phase = 0.01 * k
    return SensorFrame(
        t_us=FRAME_US * k,
        frame=k,
        gyro_frd_radps=np.array([0.3 * np.sin(phase), -0.2, 0.05 * k % 1.0]),
        accel_frd_mps2=np.array([0.4, -0.3 * np.cos(phase), -9.81]),
        mag_frd_gauss=np.array([0.21, -0.02, 0.43]) if k % 2 == 0 else None,
        sonar_range_m=1.0 + 0.001 * k if k % 5 == 0 else None,
        rotor_speed_radps=(200.0 + 0.1 * k, 230.0),
        battery_voltage_v=7.9,
        battery_current_a=2.2,
    )


def read_frames(hal: SerialHal, want: int, timeout_s: float = 2.0) -> list[SensorFrame]:
    got: list[SensorFrame] = []
    end = time.monotonic() + timeout_s
    while len(got) < want and select.select([hal], [], [], max(0.0, end - time.monotonic()))[0]:
        got.extend(hal.read_frames())
    return got


def test_1000_frames_round_trip_through_the_firmware_over_a_pty_with_none_rejected(
    board: FirmwareBoard,
) -> None:
    hal = SerialHal(board.uart_path, 921_600, sysid=3)
    try:
        start = time.perf_counter()
        for k in range(1, 1001):
            sent = sensor_frame(k)
            board.send_sensors(sent)
            (got,) = read_frames(hal, 1)
            assert got.t_us == sent.t_us and got.frame == k
            # The firmware's own quantisation: MPU-6000 and HMC5883L counts, 1 us echo timer.
            assert np.allclose(got.gyro_frd_radps, sent.gyro_frd_radps, atol=1e-3)
            assert np.allclose(got.accel_frd_mps2, sent.accel_frd_mps2, atol=3e-3)
            assert (got.mag_frd_gauss is None) == (sent.mag_frd_gauss is None)
            if sent.mag_frd_gauss is not None:
                assert got.mag_frd_gauss is not None
                assert np.allclose(got.mag_frd_gauss, sent.mag_frd_gauss, atol=1e-3)
            if sent.sonar_range_m is not None:
                assert got.sonar_range_m == pytest.approx(sent.sonar_range_m, abs=0.006)
            else:
                assert got.sonar_range_m is None
            assert got.rotor_speed_radps == pytest.approx(sent.rotor_speed_radps, abs=0.01)
            assert got.battery_voltage_v == pytest.approx(7.9, abs=0.002)
            assert got.battery_current_a == pytest.approx(2.2, abs=0.005)
            cmd = ActuatorFrame(sent.t_us, 0.5 + 0.0004 * (k % 1000), 0.52, -0.3, 0.25, True)
            hal.send(cmd)
            out = board.read_outputs(2.0)
            assert out is not None and out.answered and out.t_us == sent.t_us
            assert out.pwm_us == (round(1000 + 1000 * cmd.motor_upper), 1520, 1350, 1625)
            assert out.state == OUTPUT_NORMAL
        elapsed = time.perf_counter() - start
        assert hal.rejected == 0 and out is not None
        assert (out.frames_sent, out.accepted, out.rx_rejected, out.stale) == (1000, 1000, 0, 0)
        print(f"\n1000 frames round-tripped in {elapsed:.3f} s: {1000 / elapsed:.0f} frames/s")
    finally:
        hal.close()


def answered(board: FirmwareBoard, hal: SerialHal, k: int) -> bool:
    """One frame's round trip: the firmware's burst read, answered, its outputs read."""
    frames = read_frames(hal, 1, 0.3)
    if not frames:
        return False
    hal.send(ActuatorFrame(frames[-1].t_us, 0.6, 0.6, 0.1, 0.1, True))
    out = board.read_outputs(1.0)
    return out is not None and out.answered and out.t_us == FRAME_US * k


def test_line_faults_are_rejected_and_the_resent_frame_gets_through(board: FirmwareBoard) -> None:
    hal = SerialHal(board.uart_path, 921_600, sysid=3)
    try:
        k = 1
        board.send_sensors(sensor_frame(k))
        assert answered(board, hal, k)
        for fault in (FAULT_DROP_TX_BYTE, FAULT_FLIP_TX_BIT):
            k += 1
            board.fault(fault)
            board.send_sensors(sensor_frame(k))
            assert read_frames(hal, 1, 0.3) == []  # nothing wrong is delivered
            board.resend()
            assert answered(board, hal, k)
        assert hal.rejected >= 1  # the bit flip fails its CRC (a dropped byte may only desync)
        # A corrupted actuator frame: the firmware rejects it and keeps the frame unanswered.
        k += 1
        board.fault(FAULT_FLIP_RX_BIT)
        board.send_sensors(sensor_frame(k))
        (frame,) = read_frames(hal, 1)
        hal.send(ActuatorFrame(frame.t_us, 0.6, 0.6, 0.1, 0.1, True))
        assert board.read_outputs(0.3) is None
        assert board.query(frame.t_us).rx_rejected == 1
        hal.send(ActuatorFrame(frame.t_us, 0.6, 0.6, 0.1, 0.1, True))  # the autopilot's resend
        out = board.read_outputs(1.0)
        assert out is not None and out.answered and out.accepted == k
    finally:
        hal.close()


def test_watchdog_holds_then_cuts_when_the_autopilot_stops_and_the_link_reconnects(
    board: FirmwareBoard,
) -> None:
    hal = SerialHal(board.uart_path, 921_600, sysid=3)
    for k in range(1, 21):
        board.send_sensors(sensor_frame(k))
        assert answered(board, hal, k)
    hal.close()  # the autopilot is gone (stalled, crashed, cable out)
    last_us = FRAME_US * 20
    states: dict[int, int] = {}
    for k in range(21, 81):
        board.send_sensors(sensor_frame(k))
        states[FRAME_US * k] = board.query(FRAME_US * k).state
    hold_at = min(t for t, s in states.items() if s == OUTPUT_HOLD)
    cut_at = min(t for t, s in states.items() if s == OUTPUT_CUT)
    assert last_us + HOLD_US < hold_at <= last_us + HOLD_US + FRAME_US
    assert last_us + CUT_US < cut_at <= last_us + CUT_US + FRAME_US
    assert all(s == OUTPUT_CUT for t, s in states.items() if t >= cut_at)
    assert board.last is not None and board.last.pwm_us[:2] == (1000, 1000)  # motors off
    hold_ms, cut_ms = (hold_at - last_us) / 1000, (cut_at - last_us) / 1000
    print(f"\nwatchdog: hold {hold_ms:.0f} ms, cut {cut_ms:.0f} ms after the last actuator frame")
    hal = SerialHal(board.uart_path, 921_600, sysid=3)  # the autopilot reconnects
    try:
        k = 81
        board.send_sensors(sensor_frame(k))
        assert answered(board, hal, k)
        assert board.last is not None and board.last.state == OUTPUT_NORMAL
    finally:
        hal.close()
