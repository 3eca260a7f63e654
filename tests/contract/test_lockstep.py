"""The lockstep link over real loopback UDP, a minimal HAL peer standing in for an autopilot."""

from __future__ import annotations

import socket
import threading

import numpy as np
import pytest

import dialect
from autopilot.hal import ActuatorFrame, SensorFrame
from autopilot.hal.codec import SensorFrameAssembler, encode_actuator_frame
from sitl.lockstep import AutopilotNotAnswering, UdpLockstep

pytestmark = pytest.mark.contract


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _frame(t_us: int, frame: int) -> SensorFrame:
    return SensorFrame(t_us, frame, np.zeros(3), np.array([0.0, 0.0, -9.81]))


class EchoAutopilot(threading.Thread):
    """Answers every HAL frame with motor_upper = frame number / 1000, until `frames` frames."""

    def __init__(self, sysid: int, port: int, frames: int) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(5.0)
        self.codec, self.frames = dialect.codec(sysid, 1), frames

    def run(self) -> None:
        assembler = SensorFrameAssembler()
        answered = 0
        while answered < self.frames:
            try:
                data, addr = self.sock.recvfrom(4096)
            except TimeoutError:  # the world stopped sending: this stand-in's work is done
                break
            for msg in self.codec.parse_buffer(data) or []:
                frame = assembler.add(msg)
                if frame is not None:
                    act = ActuatorFrame(frame.t_us, motor_upper=frame.frame / 1000, armed=True)
                    self.sock.sendto(encode_actuator_frame(self.codec, act), addr)
                    answered += 1
        self.sock.close()


def test_frames_are_answered_in_lockstep() -> None:
    ports = {1: _free_port(), 2: _free_port()}
    peers = [EchoAutopilot(i, p, 20) for i, p in ports.items()]
    for p in peers:
        p.start()
    link = UdpLockstep(ports, {1: _free_port(), 2: _free_port()}, timeout_s=2.0)
    try:
        for k in range(20):
            answers = link.exchange({i: _frame(k * 10_000, k) for i in ports})
            assert set(answers) == {1, 2}
            assert all(a.t_us == k * 10_000 and a.armed for a in answers.values())
            assert answers[1].motor_upper == pytest.approx(k / 1000)
    finally:
        link.close()


def test_an_autopilot_that_never_answers_is_named() -> None:
    ports = {1: _free_port(), 7: _free_port()}
    peer = EchoAutopilot(1, ports[1], 1000)
    peer.start()
    link = UdpLockstep(ports, {}, timeout_s=0.5, startup_timeout_s=1.0)
    try:
        with pytest.raises(AutopilotNotAnswering, match=r"autopilot 7 did not answer HAL frame 0"):
            link.exchange({i: _frame(0, 0) for i in ports})
    finally:
        link.close()


def test_an_autopilot_that_stops_answering_is_named_with_the_frame() -> None:
    ports = {3: _free_port()}
    peer = EchoAutopilot(3, ports[3], 5)
    peer.start()
    link = UdpLockstep(ports, {}, timeout_s=0.5)
    try:
        for k in range(5):
            link.exchange({3: _frame(k * 10_000, k)})
        with pytest.raises(AutopilotNotAnswering) as info:
            link.exchange({3: _frame(50_000, 5)})
        assert (info.value.sysids, info.value.frame) == ([3], 5)
        assert "0.050 s sim" in str(info.value)
    finally:
        link.close()
