"""The HAL over a serial port (the MCU board of the real helicopter): the same MAVLink frames as
the SITL HAL, as a byte stream, through pyserial."""

from __future__ import annotations

from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.hal.udp_lockstep import HalFrameReader

DEFAULT_BAUD = 921_600
# A 100 Hz frame is 10 ms: longer than this and the board's watchdog has long acted.
WRITE_TIMEOUT_S = 0.1


def parse_serial_spec(spec: str) -> tuple[str, int]:
    """'/dev/ttyUSB0' or '/dev/ttyUSB0:921600' -> (device, baud)."""
    device, sep, baud = spec.rpartition(":")
    if sep and baud.isdigit() and device:
        return device, int(baud)
    return spec, DEFAULT_BAUD


class SerialHal:
    """Reads sensor frames from, and writes actuator frames to, a serial device."""

    def __init__(self, device: str, baud: int, sysid: int, compid: int = 1) -> None:
        import serial  # pyserial: only the real vehicle's shell needs it

        if baud <= 0:
            raise ValueError(f"baud {baud} must be positive")
        self._port = serial.Serial(device, baud, timeout=0, write_timeout=WRITE_TIMEOUT_S)
        self._timeout_error = serial.SerialTimeoutException
        self._reader = HalFrameReader(sysid, compid)
        self.unsent = 0  # actuator frames the board did not take within WRITE_TIMEOUT_S

    @property
    def rejected(self) -> int:
        return self._reader.rejected

    @property
    def last_error(self) -> str:
        return self._reader.last_error

    def fileno(self) -> int:
        return self._port.fileno()

    def read_frames(self) -> list[SensorFrame]:
        waiting = self._port.in_waiting
        if not waiting:
            return []
        return self._reader.feed(self._port.read(waiting))

    def send(self, act: ActuatorFrame) -> None:
        """Write one frame; a board that does not drain the line in time loses the frame (and
        perhaps its tail: its parser resyncs on the next start byte) and its watchdog holds, then
        cuts, the outputs. The autopilot flies on and counts it."""
        try:
            self._port.write(self._reader.encode(act))
        except self._timeout_error:
            self.unsent += 1

    def close(self) -> None:
        self._port.close()
