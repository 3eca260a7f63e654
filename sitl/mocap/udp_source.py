"""UdpCsvMocap: a live mocap feed received as rows of the recording format over UDP — the bridge
for a real motion-capture system: a small script on the mocap PC (Vicon DataStream, Qualisys RT,
NatNet, VRPN client …) sends one datagram per frame holding one row per rigid body:

    t_us,sysid,n,e,d,qw,qx,qy,qz\\n   (see sitl.mocap.recording; no header, '#' lines ignored)

t_us must be on the relay's clock (the relay service's clock_us, CLOCK_MONOTONIC microseconds on
the relay host for RelayService's wall clock) — or, with stamp_on_arrival, the relay stamps each
sample itself as arrival time minus latency_s (for feeders without a shared clock).
"""

from __future__ import annotations

import socket
from collections.abc import Callable
from typing import Protocol

from sitl.mocap.recording import parse_row
from sitl.mocap.sample import MocapSample
from sitl.sensors import validate

MAX_DATAGRAM = 65_535


class ReceivingSocket(Protocol):
    def recvfrom(self, bufsize: int, /) -> tuple[bytes, object]: ...

    def close(self) -> None: ...


class UdpCsvMocap:
    """A MocapSource: poll(t_us) drains the socket without blocking and returns the rows
    received, oldest capture first. Malformed rows are counted in `rejected` and skipped: one bad
    datagram from the feeder must not stop the relay."""

    def __init__(
        self,
        bind_address: tuple[str, int] = ("0.0.0.0", 5005),
        stamp_on_arrival: bool = False,
        latency_s: float = 0.0,
        sock: ReceivingSocket | None = None,
        on_reject: Callable[[str, str], None] | None = None,
    ) -> None:
        self._latency_us = round(validate.non_negative("latency_s", latency_s) * 1e6)
        self._stamp = stamp_on_arrival
        if sock is None:
            udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            udp.bind(bind_address)
            udp.setblocking(False)
            sock = udp
        self.sock = sock
        self.received = 0
        self.rejected = 0
        self._on_reject = on_reject

    def poll(self, t_us: int) -> list[MocapSample]:
        t_us = validate.integer("t_us", t_us)
        out: list[MocapSample] = []
        while True:
            try:
                data, _ = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            for line in data.decode("utf-8", errors="replace").splitlines():
                if not line.strip() or line.lstrip().startswith("#"):
                    continue
                try:
                    sample = parse_row(line)
                    if self._stamp:
                        stamped = max(t_us - self._latency_us, 0)
                        sample = MocapSample(
                            sample.sysid, stamped, sample.pos_ned_m, sample.q_ned_frd
                        )
                except ValueError as exc:
                    self.rejected += 1
                    if self._on_reject is not None:
                        self._on_reject(line, str(exc))
                    continue
                self.received += 1
                out.append(sample)
        out.sort(key=lambda s: s.capture_t_us)
        return out

    def close(self) -> None:
        self.sock.close()
