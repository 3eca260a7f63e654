"""The serial path in the loop: the world drives the MCU firmware's host build as the board.

Each vehicle gets one firmware process (firmware/boards/host): the world writes its sensor
readings in the board's raw units (IMU and magnetometer counts, sonar echo width, battery ADC
counts, encoder periods) to the process's board link (firmware/boards/host/board_link.h), the
firmware samples them on its schedule and sends its HAL burst over its UART, a pseudo-terminal,
to the autopilot, which opens it with its serial HAL (`--hal serial:/dev/pts/N`) as on the
vehicle. The autopilot's HIL_ACTUATOR_CONTROLS goes back over the pty; the firmware applies its
limits and watchdog and reports its PWM outputs, which the world turns back into actuator
commands. `FirmwareLockstep` is the world's Lockstep for this path.

A frame lost on the line (a dropped byte, a corrupted packet) goes unanswered: the world asks the
firmware to resend it after `resend_s`. With `tolerate_silence` the world does not wait past
`timeout_s` for a silent autopilot: it reads the outputs the firmware holds (its watchdog runs on
the simulated clock) and steps on.
"""

from __future__ import annotations

import math
import re
import select
import struct
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from autopilot.hal import ActuatorFrame, SensorFrame
from sitl.lockstep import AutopilotNotAnswering, UdpLockstep
from sitl.wallclock import monotonic_s

FIRMWARE_DIR = Path(__file__).resolve().parents[1] / "firmware"
HOST_BUILD = FIRMWARE_DIR / "build" / "host" / "ultraswarm-mcu"

# The firmware's output states (firmware/core/actuators.h; 0 is disarmed)
OUTPUT_NORMAL, OUTPUT_HOLD, OUTPUT_CUT = 1, 2, 3
FAULT_DROP_TX_BYTE, FAULT_FLIP_TX_BIT, FAULT_FLIP_RX_BIT = 1, 2, 3

_SENSORS = struct.Struct("<cQ3h3hB3hHHH2I")
_OUTPUTS = struct.Struct("<Q4HBB4I")


class FirmwareError(RuntimeError):
    pass


def build_firmware() -> Path:
    """Build the firmware's host build (make; nothing to do when it is up to date)."""
    result = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE_DIR), f"PYTHON={sys.executable}", "all"],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise FirmwareError(f"firmware build failed:\n{result.stdout}{result.stderr}")
    return HOST_BUILD


def _header_constants(path: Path) -> dict[str, float]:
    """The numeric #defines of a firmware header (one home for the board's scales: the C)."""
    out: dict[str, float] = {}
    for name, expr in re.findall(r"^#define (MCU_\w+) (.+)$", path.read_text(), re.M):
        text = re.sub(r"(?<=[\d.])[fu]\b", "", expr.split("/*")[0]).strip()
        if re.fullmatch(r"[\d.eE+\-*/() ]+", text):
            out[name] = float(eval(text, {"__builtins__": {}}))  # arithmetic on literals only
    return out


SCALES = _header_constants(FIRMWARE_DIR / "core" / "sensors.h")
PWM = _header_constants(FIRMWARE_DIR / "core" / "actuators.h")


def _counts(x: float, scale: float) -> int:
    return max(-32768, min(32767, round(x * scale)))


def raw_sensors(frame: SensorFrame) -> bytes:
    """The 'S' record: a SensorFrame as the board's hardware would read it."""
    s = SCALES
    gyro = [_counts(v, s["MCU_GYRO_LSB_PER_RADPS"]) for v in frame.gyro_frd_radps]
    accel = [_counts(v, s["MCU_ACCEL_LSB_PER_MPS2"]) for v in frame.accel_frd_mps2]
    fresh = 0
    mag = [0, 0, 0]
    if frame.mag_frd_gauss is not None:
        fresh |= 1
        mag = [_counts(v, s["MCU_MAG_LSB_PER_GAUSS"]) for v in frame.mag_frd_gauss]
    echo_us = 0
    if frame.sonar_range_m is not None:
        fresh |= 2
        echo_us = max(1, min(65535, round(frame.sonar_range_m * s["MCU_SONAR_US_PER_M"])))
    volts_per_count = s["MCU_ADC_VREF_V"] / s["MCU_ADC_FULL_SCALE"]

    def adc(value: float, per_count: float) -> int:
        return 0 if math.isnan(value) else max(0, min(4095, round(value / per_count)))

    adc_v = adc(frame.battery_voltage_v, volts_per_count * s["MCU_BATTERY_DIVIDER"])
    adc_i = adc(frame.battery_current_a, volts_per_count / s["MCU_CURRENT_V_PER_A"])
    timeout_us = s["MCU_ENCODER_TIMEOUT_US"]
    periods = []
    for w in frame.rotor_speed_radps:
        period = 2.0 * math.pi * 1e6 / w if w > 0 else math.inf
        periods.append(round(period) if period < timeout_us else 0)
    return _SENSORS.pack(b"S", frame.t_us, *gyro, *accel, fresh, *mag, echo_us, adc_v, adc_i,
                         *periods)  # fmt: skip


@dataclass(frozen=True)
class BoardOutputs:
    """The firmware's 'P' record: its PWM outputs for the frame at t_us and its counters."""

    t_us: int
    pwm_us: tuple[int, int, int, int]  # upper motor, lower motor, roll servo, pitch servo
    state: int
    answered: bool
    frames_sent: int
    accepted: int
    rx_rejected: int
    stale: int

    def actuator_frame(self, t_us: int) -> ActuatorFrame:
        """What the PWM outputs command, as the world's actuator frame."""
        lo, hi, mid = PWM["MCU_PWM_MIN_US"], PWM["MCU_PWM_MAX_US"], PWM["MCU_PWM_CENTRE_US"]
        up, low, roll, pitch = self.pwm_us
        return ActuatorFrame(
            t_us,
            (up - lo) / (hi - lo),
            (low - lo) / (hi - lo),
            (roll - mid) / (hi - mid),
            (pitch - mid) / (hi - mid),
            armed=self.state in (OUTPUT_NORMAL, OUTPUT_HOLD),
        )


class FirmwareBoard:
    """One firmware host process; `uart_path` is its pty for the autopilot."""

    def __init__(self, sysid: int, exe: Path = HOST_BUILD) -> None:
        if not exe.exists():
            raise FirmwareError(f"no firmware host build at {exe}: make -C firmware")
        self.sysid = sysid
        self.process = subprocess.Popen(
            [str(exe), "--sysid", str(sysid)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            bufsize=0,
            start_new_session=True,
        )
        assert self.process.stdin is not None and self.process.stdout is not None
        self._in, self._out = self.process.stdin, self.process.stdout
        head = self._read(3, 5.0)
        if head[:1] != b"U":
            raise FirmwareError(f"firmware {sysid}: expected its UART first, got {head!r}")
        self.uart_path = self._read(int.from_bytes(head[1:3], "little"), 5.0).decode()
        self.last: BoardOutputs | None = None

    def fileno(self) -> int:
        return self._out.fileno()

    def _read(self, n: int, timeout_s: float) -> bytes:
        data = b""
        end = monotonic_s() + timeout_s
        while len(data) < n:
            left = end - monotonic_s()
            if left <= 0 or not select.select([self._out], [], [], left)[0]:
                raise FirmwareError(f"firmware {self.sysid}: silent on its board link")
            chunk = self._out.read(n - len(data))
            if not chunk:
                raise FirmwareError(f"firmware {self.sysid} exited ({self.process.poll()})")
            data += chunk
        return data

    def send_sensors(self, frame: SensorFrame) -> None:
        self._in.write(raw_sensors(frame))

    def resend(self) -> None:
        self._in.write(b"R")

    def query(self, t_us: int) -> BoardOutputs:
        """The outputs at t_us without a new frame (the watchdog between frames)."""
        self._in.write(b"Q" + struct.pack("<Q", t_us))
        while True:
            out = self.read_outputs(5.0)
            if out is None:
                raise FirmwareError(f"firmware {self.sysid}: no outputs for its query")
            if out.t_us == t_us:  # the reply (or the late answer just before it)
                return out

    def fault(self, kind: int) -> None:
        """Inject a line fault (FAULT_*) on the next burst sent or byte received."""
        self._in.write(b"F" + bytes((kind,)))

    def read_outputs(self, timeout_s: float) -> BoardOutputs | None:
        """The next 'P' record, or None when none came within timeout_s."""
        if not select.select([self._out], [], [], timeout_s)[0]:
            return None
        head = self._read(1, 5.0)  # select said a record is there
        if head != b"P":
            raise FirmwareError(f"firmware {self.sysid}: unexpected link record {head!r}")
        t_us, *rest = _OUTPUTS.unpack(self._read(_OUTPUTS.size, 5.0))
        pwm = (rest[0], rest[1], rest[2], rest[3])
        self.last = BoardOutputs(t_us, pwm, rest[4], bool(rest[5]), *rest[6:])
        return self.last

    def close(self) -> None:
        if self.process.poll() is None:
            try:
                self._in.write(b"X")
                self.process.wait(timeout=2.0)
            except (OSError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait()
        self._in.close()
        self._out.close()


class FirmwareLockstep:
    """The world's Lockstep through one firmware host process per vehicle (sysid -> its own
    MAVLink port for the relay's packets)."""

    def __init__(
        self,
        mavlink_ports: Mapping[int, int],
        *,
        exe: Path | None = None,
        timeout_s: float = 5.0,
        startup_timeout_s: float = 30.0,
        resend_s: float = 0.25,
        tolerate_silence: bool = False,
    ) -> None:
        exe = exe or build_firmware()
        self.boards = {i: FirmwareBoard(i, exe) for i in mavlink_ports}
        self.uart_paths = {i: b.uart_path for i, b in self.boards.items()}
        # The relay's packets travel as in SITL's UDP path: its lockstep without HAL ports.
        self._relay = UdpLockstep({}, mavlink_ports)
        self.timeout_s, self.startup_timeout_s = timeout_s, startup_timeout_s
        self.resend_s, self.tolerate_silence = resend_s, tolerate_silence
        self.resends = 0
        self.unanswered = 0
        self._started = False

    def send_mavlink(self, packets: list[tuple[int, bytes]]) -> None:
        self._relay.send_mavlink(packets)

    def exchange(self, frames: Mapping[int, SensorFrame]) -> dict[int, ActuatorFrame]:
        t_us = next(iter(frames.values())).t_us
        for i, f in frames.items():
            self.boards[i].send_sensors(f)
        limit = self.timeout_s if self._started else self.startup_timeout_s
        start = last_send = monotonic_s()
        answers: dict[int, ActuatorFrame] = {}
        while len(answers) < len(frames):
            now = monotonic_s()
            waiting = [i for i in frames if i not in answers]
            if now - start > limit:
                if not (self.tolerate_silence and self._started):
                    frame_no = next(iter(frames.values())).frame
                    raise AutopilotNotAnswering(waiting, frame_no, t_us, now - start)
                for i in waiting:
                    answers[i] = self.boards[i].query(t_us).actuator_frame(t_us)
                    self.unanswered += 1
                break
            if now - last_send > self.resend_s:
                for i in waiting:  # a frame lost on the line, or an autopilot starting up
                    self.boards[i].resend()
                    self.resends += 1
                last_send = now
            ready, _, _ = select.select([self.boards[i] for i in waiting], [], [], 0.05)
            for board in ready:
                out = board.read_outputs(0.0)
                if out is not None and out.answered and out.t_us == t_us:
                    answers[board.sysid] = out.actuator_frame(t_us)
        self._started = True
        return answers

    def close(self) -> None:
        for b in self.boards.values():
            b.close()
        self._relay.close()
