"""The serial HAL (the MCU link of the real helicopter) through a pseudo-terminal pair."""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import dialect
from autopilot.hal.codec import encode_sensor_frame
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.hal.serial_link import DEFAULT_BAUD, SerialHal, parse_serial_spec
from dialect import mavlink

pytestmark = pytest.mark.contract


@pytest.fixture
def pty_hal():
    master, slave = os.openpty()
    hal = SerialHal(os.ttyname(slave), 921_600, sysid=3)
    yield master, hal
    hal.close()
    os.close(master)
    os.close(slave)


def frame(t_us: int, n: int, sonar: float | None = 0.5) -> SensorFrame:
    return SensorFrame(
        t_us,
        n,
        np.array([0.01, -0.02, 0.03]),
        np.array([0.1, 0.2, -9.8]),
        mag_frd_gauss=np.array([0.2, 0.0, 0.4]),
        sonar_range_m=sonar,
        rotor_speed_radps=(210.0, 230.0),
        battery_voltage_v=3.9,
        battery_current_a=2.0,
    )


def read_all(hal: SerialHal, want: int) -> list[SensorFrame]:
    got: list[SensorFrame] = []
    while len(got) < want and select.select([hal], [], [], 2.0)[0]:
        got.extend(hal.read_frames())
    return got


def test_frames_across_split_writes_and_garbage(pty_hal) -> None:
    master, hal = pty_hal
    mcu = dialect.codec(3, mavlink.MAV_COMP_ID_PERIPHERAL)
    bursts = [
        encode_sensor_frame(mcu, frame(2500 * k, k, None if k % 2 else 0.5)) for k in range(1, 6)
    ]
    stream = b"\x00\xffnoise" + bursts[0] + bursts[1][:17]
    os.write(master, stream)
    os.write(master, bursts[1][17:] + b"\xfd\x01" + b"".join(bursts[2:]))
    got = read_all(hal, 4)
    # Noise before a start byte is skipped; a spurious start byte in the stream can swallow the
    # burst after it (MAVLink resynchronises on the next packet): that frame is lost, the
    # simulator or MCU resends, and nothing wrong is ever delivered.
    numbers = [f.frame for f in got]
    assert numbers[:2] == [1, 2] and numbers[-2:] == [4, 5] and numbers == sorted(set(numbers))
    assert got[0].sonar_range_m is None and got[1].t_us == 5000  # odd frames carry no sonar
    assert got[1].sonar_range_m == pytest.approx(0.5)
    assert np.allclose(got[2].gyro_frd_radps, [0.01, -0.02, 0.03], atol=1e-6)
    assert got[3].rotor_speed_radps == pytest.approx((210.0, 230.0))


def test_actuators_go_back_down_the_line(pty_hal) -> None:
    master, hal = pty_hal
    hal.send(ActuatorFrame(12_500, 0.4, 0.45, -0.1, 0.2, True))
    assert select.select([master], [], [], 2.0)[0]
    (msg,) = dialect.codec(0, 0).parse_buffer(os.read(master, 4096))
    assert msg.get_type() == "HIL_ACTUATOR_CONTROLS" and msg.time_usec == 12_500
    assert msg.controls[:4] == pytest.approx([0.4, 0.45, -0.1, 0.2])
    assert msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_a_board_that_stops_reading_costs_frames_not_the_autopilot(pty_hal) -> None:
    """The line fills when the board is stalled (or, in SITL, not scheduled): a write that times
    out loses its frame and is counted; the next frames go through once the board reads."""
    master, hal = pty_hal
    k = 0
    while hal.unsent == 0:
        k += 1
        assert k < 100_000, "a pty never filled"
        hal.send(ActuatorFrame(10_000 * k, 0.5, 0.5, 0.0, 0.0, True))
    assert hal.unsent == 1
    while select.select([master], [], [], 0.05)[0]:
        os.read(master, 65536)  # the board catches up
    hal.send(ActuatorFrame(10_000 * (k + 1), 0.5, 0.5, 0.0, 0.0, True))
    assert hal.unsent == 1
    assert select.select([master], [], [], 1.0)[0]


def test_a_hal_frame_without_its_imu_is_skipped_not_fatal(pty_hal) -> None:
    master, hal = pty_hal
    mcu = dialect.codec(3, mavlink.MAV_COMP_ID_PERIPHERAL)
    lone = mcu.us_hal_frame_encode(100, 1, 0, 0, 0, 0, 1, 1).pack(mcu)
    os.write(master, lone + encode_sensor_frame(mcu, frame(200, 2)))
    got = read_all(hal, 1)
    assert [f.frame for f in got] == [2] and hal.rejected == 1


def test_serial_spec() -> None:
    assert parse_serial_spec("/dev/ttyUSB0:115200") == ("/dev/ttyUSB0", 115200)
    assert parse_serial_spec("/dev/ttyAMA0") == ("/dev/ttyAMA0", DEFAULT_BAUD)


def test_the_autopilot_exits_cleanly_when_its_board_goes_away(tmp_path) -> None:
    """Unplugged (here: the pty's other end closed), the process says so and exits 3, flight
    log closed, no traceback."""
    master, slave = os.openpty()
    ports = []
    for _ in range(2):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            ports.append(sock.getsockname()[1])
    cmd = [sys.executable, "-m", "autopilot.cli", "--sysid", "3", "--hal",
           f"serial:{os.ttyname(slave)}", "--mavlink-port", str(ports[0]), "--mavlink-host",
           "127.0.0.1", "--gcs", f"127.0.0.1:{ports[1]}", "--params", str(tmp_path / "v.params"),
           "--log-dir", str(tmp_path / "logs")]  # fmt: skip
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    try:
        os.close(slave)
        end = time.monotonic() + 30.0
        started = ""
        while "MAVLink port" not in started and time.monotonic() < end:
            started += proc.stderr.readline() if proc.stderr else ""
        assert "MAVLink port" in started, started
        os.close(master)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 3, err
    assert "lost after 0 frames" in err and "Traceback" not in err, err
