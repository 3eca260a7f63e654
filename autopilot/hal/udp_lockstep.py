"""The SITL HAL client: sensor frames arrive as UDP datagrams from the simulator, each answered
with the actuator frame of the same time_usec to the address it came from (lockstep).

The byte-stream parsing (`HalFrameReader`) is shared with the serial HAL of the real vehicle.
"""

from __future__ import annotations

import socket

import dialect
from autopilot.hal.codec import SensorFrameAssembler, encode_actuator_frame
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from dialect.fast_parse import parse

RECV_BYTES = 65535


class HalFrameReader:
    """MAVLink bytes of the HAL link -> completed SensorFrames. Malformed bursts (a US_HAL_FRAME
    without its HIL_SENSOR, a wrong HAL version, bad CRCs) are counted in `rejected` and skipped:
    a lost frame is answered by the simulator's resend, a crash would stop the vehicle."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.mav = dialect.codec(sysid, compid)
        self._assembler = SensorFrameAssembler()
        self.rejected = 0
        self.last_error = ""

    def feed(self, data: bytes) -> list[SensorFrame]:
        frames = []
        for msg in parse(self.mav, data):
            if msg.get_type() == "BAD_DATA":
                self.rejected += 1
                continue
            try:
                frame = self._assembler.add(msg)
            except ValueError as exc:
                self.rejected += 1
                self.last_error = str(exc)
                continue
            if frame is not None:
                frames.append(frame)
        return frames

    def encode(self, act: ActuatorFrame) -> bytes:
        data = encode_actuator_frame(self.mav, act)
        self.mav.seq = (self.mav.seq + 1) % 256  # pack() leaves the sequence to send()
        return data


class UdpLockstepHal:
    """Binds host:port; `read_frames()` takes every datagram waiting (non-blocking), `send()`
    answers the sender of the latest frame.

    The port is bound exclusively (no SO_REUSEADDR): a second autopilot on a port in use would
    share it, take the first one's frames and answer another world; it is refused instead, with
    an OSError that names the port."""

    def __init__(self, host: str, port: int, sysid: int, compid: int = 1) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise OSError(exc.errno, f"HAL port {host}:{port}: {exc.strerror}") from None
        self._sock.setblocking(False)
        self._reader = HalFrameReader(sysid, compid)
        self.peer: tuple[str, int] | None = None

    @property
    def rejected(self) -> int:
        return self._reader.rejected

    @property
    def last_error(self) -> str:
        return self._reader.last_error

    def fileno(self) -> int:
        return self._sock.fileno()

    def read_frames(self) -> list[SensorFrame]:
        frames: list[SensorFrame] = []
        while True:
            try:
                data, addr = self._sock.recvfrom(RECV_BYTES)
            except (BlockingIOError, InterruptedError):
                return frames
            got = self._reader.feed(data)
            if got:
                self.peer = addr
                frames.extend(got)

    def send(self, act: ActuatorFrame) -> None:
        if self.peer is not None:
            self._sock.sendto(self._reader.encode(act), self.peer)

    def close(self) -> None:
        self._sock.close()
