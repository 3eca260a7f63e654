"""Lockstep between the world and the autopilots.

The world sends each autopilot its sensor frame and steps only when every autopilot has answered
with the actuator frame for that instant (same time_usec). `UdpLockstep` carries frames to
autopilot processes over loopback UDP (each autopilot binds its HAL port and answers the sender);
`InProcessLockstep` calls in-process vehicles through the autopilot's public step API, with the
frames either as they are (float64) or as the HAL link carries them (`wire=True`: encoded and
decoded by the HAL codec, float32 and whole centimetres, exactly what an autopilot process
sees). Either way an autopilot that does not answer is named, with the frame, in
AutopilotNotAnswering.
"""

from __future__ import annotations

import select
import socket
from collections.abc import Mapping
from typing import Protocol

import dialect
from autopilot.hal import ActuatorFrame, SensorFrame
from autopilot.hal.codec import decode_actuator_frame, encode_sensor_frame
from autopilot.hal.udp_lockstep import HalFrameReader
from dialect import mavlink
from dialect.fast_parse import parse
from sitl.wallclock import monotonic_s

HAL_COMPONENT = mavlink.MAV_COMP_ID_PERIPHERAL  # the MCU board's identity on the HAL link
LOOPBACK = "127.0.0.1"


class AutopilotNotAnswering(RuntimeError):
    def __init__(self, sysids: list[int], frame: int, t_us: int, waited_s: float) -> None:
        self.sysids, self.frame, self.t_us = sysids, frame, t_us
        names = ", ".join(f"autopilot {i}" for i in sysids)
        super().__init__(
            f"{names} did not answer HAL frame {frame} (t = {t_us / 1e6:.3f} s sim) "
            f"within {waited_s:.1f} s"
        )


class Lockstep(Protocol):
    def exchange(self, frames: Mapping[int, SensorFrame]) -> dict[int, ActuatorFrame]: ...
    def send_mavlink(self, packets: list[tuple[int, bytes]]) -> None: ...
    def close(self) -> None: ...


class UdpLockstep:
    """Frames to autopilot processes: vehicle sysid -> its HAL port and its MAVLink port."""

    def __init__(
        self,
        hal_ports: Mapping[int, int],
        mavlink_ports: Mapping[int, int],
        *,
        timeout_s: float = 5.0,
        startup_timeout_s: float = 30.0,
        resend_s: float = 0.25,
    ) -> None:
        self.hal_addrs = {i: (LOOPBACK, p) for i, p in hal_ports.items()}
        self.mavlink_addrs = {i: (LOOPBACK, p) for i, p in mavlink_ports.items()}
        self._sysid_of = {addr: i for i, addr in self.hal_addrs.items()}
        self.timeout_s, self.startup_timeout_s, self.resend_s = (
            timeout_s,
            startup_timeout_s,
            resend_s,
        )
        self._hal = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._hal.bind((LOOPBACK, 0))
        self._hal.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._relay.bind((LOOPBACK, 0))
        self._codecs = {i: dialect.codec(i, HAL_COMPONENT) for i in hal_ports}
        self._parser = dialect.codec(0, 0)
        self._started = False

    def send_mavlink(self, packets: list[tuple[int, bytes]]) -> None:
        for sysid, data in packets:
            addr = self.mavlink_addrs.get(sysid)
            if addr is not None:
                self._relay.sendto(data, addr)

    def exchange(self, frames: Mapping[int, SensorFrame]) -> dict[int, ActuatorFrame]:
        wire = {i: encode_sensor_frame(self._codecs[i], f) for i, f in frames.items()}
        t_us = next(iter(frames.values())).t_us
        frame_no = next(iter(frames.values())).frame
        for i, data in wire.items():
            self._hal.sendto(data, self.hal_addrs[i])
        limit = self.timeout_s if self._started else self.startup_timeout_s
        start = last_send = monotonic_s()
        answers: dict[int, ActuatorFrame] = {}
        while len(answers) < len(frames):
            now = monotonic_s()
            if now - start > limit:
                raise AutopilotNotAnswering(
                    sorted(set(frames) - set(answers)), frame_no, t_us, now - start
                )
            if not self._started and now - last_send > self.resend_s:
                # Autopilots still starting up: their HAL socket may not be bound yet.
                for i in set(frames) - set(answers):
                    self._hal.sendto(wire[i], self.hal_addrs[i])
                last_send = now
            ready, _, _ = select.select([self._hal], [], [], 0.05)
            if not ready:
                continue
            data, addr = self._hal.recvfrom(4096)
            sysid = self._sysid_of.get(addr)
            if sysid is None or sysid not in frames:
                continue
            for msg in parse(self._parser, data):
                if (
                    isinstance(msg, mavlink.MAVLink_hil_actuator_controls_message)
                    and msg.time_usec == t_us
                ):
                    answers[sysid] = decode_actuator_frame(msg)
        self._started = True
        return answers

    def close(self) -> None:
        self._hal.close()
        self._relay.close()


class SteppableVehicle(Protocol):
    """The autopilot's public step API, as the world uses it in-process."""

    def step(self, frame: SensorFrame) -> ActuatorFrame: ...
    def receive_mavlink(self, data: bytes, peer: object) -> None: ...


class HalWire:
    """One vehicle's HAL link without the socket: frames encoded and decoded by the HAL codec,
    the world's side and the autopilot's, so they come out as a process would have them."""

    def __init__(self, sysid: int) -> None:
        self._world = dialect.codec(sysid, HAL_COMPONENT)
        self._autopilot = HalFrameReader(sysid, 1)
        self._parser = dialect.codec(0, 0)

    def sensors(self, frame: SensorFrame) -> SensorFrame:
        (received,) = self._autopilot.feed(encode_sensor_frame(self._world, frame))
        return received

    def actuators(self, act: ActuatorFrame) -> ActuatorFrame:
        (msg,) = parse(self._parser, self._autopilot.encode(act))
        return decode_actuator_frame(msg)


class InProcessLockstep:
    """Vehicles stepped in this process: batch regression and design runs, and the in-process
    SITL. wire: carry the frames as the HAL link does (see the module docstring)."""

    RELAY_PEER = "relay"

    def __init__(self, vehicles: Mapping[int, SteppableVehicle], wire: bool = False) -> None:
        self.vehicles = dict(vehicles)
        self._wires = {i: HalWire(i) for i in self.vehicles} if wire else None

    def send_mavlink(self, packets: list[tuple[int, bytes]]) -> None:
        for sysid, data in packets:
            vehicle = self.vehicles.get(sysid)
            if vehicle is not None:
                vehicle.receive_mavlink(data, self.RELAY_PEER)

    def exchange(self, frames: Mapping[int, SensorFrame]) -> dict[int, ActuatorFrame]:
        wires = self._wires
        if wires is None:
            return {i: self.vehicles[i].step(f).clipped() for i, f in frames.items()}
        return {
            i: wires[i].actuators(self.vehicles[i].step(wires[i].sensors(f)))
            for i, f in frames.items()
        }

    def close(self) -> None:
        pass
