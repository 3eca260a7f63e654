"""RelayService: a TrackingRelay on a real UDP socket — the arena's relay process.

The clock is injected (a function returning t_us), so the same service runs on sim time in a SITL
process or on the wall clock in the arena. Packets go to each vehicle's (host, port) as tick()
says; the relay itself stays pure.

    python -m sitl.mocap.service --replay flight.csv --dest 1=127.0.0.1:14561 --dest 2=...

serves a recorded feed on the wall clock (the recording's first capture is played at start);
`--udp-in 5005` serves a live feed instead (see sitl.mocap.udp_source).
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Protocol

from sitl.mocap.recording import ReplayMocap
from sitl.mocap.relay import RelayConfig, TrackingRelay
from sitl.mocap.sample import MAX_VEHICLE_SYSID, MocapSource
from sitl.mocap.udp_source import UdpCsvMocap


class DatagramSocket(Protocol):
    def sendto(self, data: bytes, address: tuple[str, int], /) -> int: ...

    def close(self) -> None: ...


def wall_clock_us() -> int:
    """Monotonic wall time in microseconds (the arena's relay clock)."""
    return time.monotonic_ns() // 1000


class RelayService:
    """Runs a TrackingRelay for the vehicles in destinations (sysid -> (host, port)).

    sock: any object with sendto/close (a UDP socket bound to bind_address when None).
    """

    def __init__(
        self,
        source: MocapSource,
        destinations: Mapping[int, tuple[str, int]],
        clock_us: Callable[[], int],
        config: RelayConfig | None = None,
        seed: int = 0,
        sock: DatagramSocket | None = None,
        bind_address: tuple[str, int] = ("0.0.0.0", 0),
    ) -> None:
        if not destinations:
            raise ValueError("destinations must name at least one vehicle")
        for sysid, addr in destinations.items():
            if not isinstance(sysid, int) or not 1 <= sysid <= MAX_VEHICLE_SYSID:
                raise ValueError(f"destination sysid {sysid!r} is not in 1..250")
            if (
                not isinstance(addr, tuple)
                or len(addr) != 2
                or not isinstance(addr[0], str)
                or not isinstance(addr[1], int)
                or not 0 < addr[1] < 65536
            ):
                raise ValueError(f"destination {sysid}: {addr!r} is not a (host, port) pair")
        base = config if config is not None else RelayConfig()
        self.relay = TrackingRelay(
            source, replace(base, destinations=tuple(sorted(destinations))), seed
        )
        self.destinations = dict(destinations)
        self.clock_us = clock_us
        if sock is None:
            udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            udp.bind(bind_address)
            sock = udp
        self.sock = sock
        self.sent = 0
        self.send_errors = 0

    def step(self) -> int:
        """One tick at the clock's time; returns how many datagrams were sent."""
        sent = 0
        for dest, data in self.relay.tick(self.clock_us()):
            try:
                self.sock.sendto(data, self.destinations[dest])
                sent += 1
            except OSError:
                # A vehicle that is down must not stop the relay serving the others.
                self.send_errors += 1
        self.sent += sent
        return sent

    def run(
        self,
        should_stop: Callable[[], bool],
        period_s: float = 0.001,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        """step() every period_s until should_stop() (the shell's loop; sleep is injectable)."""
        while not should_stop():
            self.step()
            sleep(period_s)

    def close(self) -> None:
        self.sock.close()


def _parse_dest(text: str) -> tuple[int, tuple[str, int]]:
    try:
        sysid, addr = text.split("=", 1)
        host, port = addr.rsplit(":", 1)
        return int(sysid), (host, int(port))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--dest {text!r}: use SYSID=HOST:PORT") from exc


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="The UltraSwarm tracking relay over UDP, serving a recorded or a live feed."
    )
    feed = parser.add_mutually_exclusive_group(required=True)
    feed.add_argument("--replay", help="recording to play (ultraswarm-mocap v1 CSV)")
    feed.add_argument(
        "--udp-in", type=int, metavar="PORT", help="receive live rows of the format on this port"
    )
    parser.add_argument(
        "--stamp-on-arrival",
        type=float,
        metavar="LATENCY_S",
        help="live feed: stamp captures on arrival minus this latency (no shared clock)",
    )
    parser.add_argument("--dest", type=_parse_dest, action="append", required=True)
    defaults = RelayConfig()
    parser.add_argument("--pose-hz", type=float, default=defaults.pose_rate_hz)
    parser.add_argument("--neighbor-hz", type=float, default=defaults.neighbor_rate_hz)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    source: ReplayMocap | UdpCsvMocap
    if args.replay is not None:
        probe = ReplayMocap(args.replay)
        if probe.first_capture_t_us is None:
            print(f"{args.replay}: no samples", file=sys.stderr)
            return 1
        # Play the recording's first capture now, on the relay's wall clock.
        offset_us = wall_clock_us() - probe.first_capture_t_us
        replay = ReplayMocap(args.replay, time_offset_us=offset_us)
        source, done = replay, lambda: replay.remaining == 0
    else:
        stamp = args.stamp_on_arrival is not None
        source = UdpCsvMocap(
            ("0.0.0.0", args.udp_in), stamp_on_arrival=stamp, latency_s=args.stamp_on_arrival or 0.0
        )
        done = lambda: False  # noqa: E731 - until interrupted
    config = RelayConfig(pose_rate_hz=args.pose_hz, neighbor_rate_hz=args.neighbor_hz)
    service = RelayService(source, dict(args.dest), wall_clock_us, config, args.seed)
    try:
        service.run(done)
    except KeyboardInterrupt:
        pass
    finally:
        service.close()
    print(f"sent {service.sent} datagrams, {service.send_errors} send errors")
    return 0


if __name__ == "__main__":
    sys.exit(main())
