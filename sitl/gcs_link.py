"""Faults on the links between the vehicles and the ground stations: loss, delay, jitter, outages.

The tracking relay has its radio model (sitl/mocap/relay.py); this is the other radio, the
telemetry link to the GCS. A proxy sits between every vehicle and every GCS port: vehicle i sends
its MAVLink to a proxy socket of its own (one per GCS port) instead of the GCS port itself, and
the proxy forwards each datagram, both ways, through a seeded fault model. The GCS sees the
proxy socket as the vehicle's address, so its answers come back the same way.

    [gcs_link]                # every vehicle's link, both directions
    loss = 0.3                # probability a datagram is lost (each direction on its own)
    delay_ms = 200.0          # one-way delay
    jitter_ms = 20.0          # plus uniform 0..jitter; datagrams stay in order per direction
    [[gcs_link.vehicle]]      # overrides for one vehicle
    sysid = 2
    loss = 0.5
    [[event]]
    kind = "gcs_outage"       # the vehicle's GCS link is down both ways in [start_s, end_s)
    sysid = 1
    start_s = 20.0
    end_s = 25.0

Loss and outages are judged per datagram. Delay, jitter and outage windows run on simulated
time, like every other scenario event, so the vehicle (whose mission and command timeouts are on
its own clock) meets the same link at any speed-up; at speed 1 that is also the wall-clock delay
the ground station sees. The model is pure (`LinkModel`); `GcsLinkProxy` is its socket shell, a
thread started with the SITL processes.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import select
import socket
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

UDP_MAX_BYTES = 65535
POLL_S = 0.05  # wall seconds between looks when nothing is queued
SEND_POLL_S = 0.001  # while datagrams wait for their (simulated) time
UP, DOWN = 0, 1  # vehicle -> GCS, GCS -> vehicle


@dataclass(frozen=True, slots=True)
class LinkFaults:
    """One vehicle's GCS link (both directions). Outages: [start_s, end_s) of simulated time."""

    loss: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.loss) and 0.0 <= self.loss < 1.0):
            raise ValueError(f"gcs_link.loss {self.loss:g} is not in [0, 1)")
        for name in ("delay_ms", "jitter_ms"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 60_000.0):
                raise ValueError(f"gcs_link.{name} {value:g} is not in 0..60000")
        for start, end in self.outages:
            if not 0.0 <= start < end:
                raise ValueError(f"gcs_outage {start:g}..{end:g} s: needs 0 <= start_s < end_s")

    @property
    def faulty(self) -> bool:
        return bool(self.loss or self.delay_ms or self.jitter_ms or self.outages)


class LinkModel:
    """The fault model of one direction of one vehicle's link. Pure: times come in."""

    def __init__(self, faults: LinkFaults, seed: Sequence[int]) -> None:
        self.faults = faults
        self._rng = np.random.default_rng(list(seed))
        self._last_due_s = -math.inf
        self.passed = 0
        self.lost = 0

    def due_s(self, sim_s: float) -> float | None:
        """When a datagram sent at sim_s leaves the far end (simulated time), None: lost."""
        f = self.faults
        lost = self._rng.random() < f.loss  # drawn for every datagram: a seed fixes the pattern
        jitter_s = self._rng.uniform(0.0, f.jitter_ms) * 1e-3 if f.jitter_ms else 0.0
        if lost or any(start <= sim_s < end for start, end in f.outages):
            self.lost += 1
            return None
        due = max(sim_s + f.delay_ms * 1e-3 + jitter_s, self._last_due_s)  # in order
        self._last_due_s = due
        self.passed += 1
        return due


class GcsLinkProxy:
    """UDP proxy for every vehicle and GCS port. `gcs_targets(sysid)` are the ports to give
    vehicle sysid as its --gcs; `start()` / `close()` run and stop the forwarding thread."""

    def __init__(
        self,
        faults: Mapping[int, LinkFaults],
        gcs_ports: Sequence[int],
        vehicle_ports: Mapping[int, int],
        seed: int,
        sim_time_s: Callable[[], float],
        host: str = "127.0.0.1",
    ) -> None:
        self._host = host
        self._sim_time_s = sim_time_s
        self._socks: dict[socket.socket, tuple[int, int]] = {}  # -> (sysid, gcs port)
        self._ports: dict[int, list[int]] = {}
        self.models: dict[tuple[int, int, int], LinkModel] = {}  # (sysid, gcs port, direction)
        self._vehicle_addr = {i: (host, p) for i, p in vehicle_ports.items()}
        try:
            for sysid in vehicle_ports:
                f = faults.get(sysid, LinkFaults())
                for port in gcs_ports:
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    self._socks[s] = (sysid, port)
                    s.bind((host, 0))
                    s.setblocking(False)
                    self._ports.setdefault(sysid, []).append(int(s.getsockname()[1]))
                    for direction in (UP, DOWN):
                        self.models[(sysid, port, direction)] = LinkModel(
                            f, (seed, sysid, port, direction)
                        )
        except OSError:
            self.close()
            raise
        self._queue: list[tuple[float, int, socket.socket, tuple[str, int], bytes]] = []
        self._n = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-link-proxy", daemon=True)

    def gcs_targets(self, sysid: int) -> list[tuple[str, int]]:
        return [(self._host, p) for p in self._ports.get(sysid, [])]

    def start(self) -> GcsLinkProxy:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for s in self._socks:
            s.close()

    def _run(self) -> None:
        socks = list(self._socks)
        while not self._stop.is_set():
            # The simulated clock moves on its own: look again soon while anything waits.
            wait_s = SEND_POLL_S if self._queue else POLL_S
            try:
                readable, _, _ = select.select(socks, [], [], wait_s)
            except (OSError, ValueError):
                return  # closed under us
            for s in readable:
                self._receive(s)
            now = self._sim_time_s()
            while self._queue and self._queue[0][0] <= now:
                _due, _n, s, addr, data = heapq.heappop(self._queue)
                with contextlib.suppress(OSError):  # nobody listening (yet): UDP forgets it
                    s.sendto(data, addr)

    def _receive(self, s: socket.socket) -> None:
        sysid, port = self._socks[s]
        vehicle = self._vehicle_addr[sysid]
        while True:
            try:
                data, addr = s.recvfrom(UDP_MAX_BYTES)
            except (BlockingIOError, ConnectionRefusedError):
                return
            except OSError:
                return
            direction, dest = (UP, (self._host, port)) if addr == vehicle else (DOWN, vehicle)
            due = self.models[(sysid, port, direction)].due_s(self._sim_time_s())
            if due is not None:
                self._n += 1
                heapq.heappush(self._queue, (due, self._n, s, dest, data))
