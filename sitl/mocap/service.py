"""RelayService: a TrackingRelay on a real UDP socket — the arena's relay process.

The clock is injected (a function returning t_us), so the same service runs on sim time in a SITL
process or on the wall clock in the arena. Packets go to each vehicle's (host, port) as tick()
says; the relay itself stays pure.

    python -m sitl.mocap.service --replay flight.csv --dest 1=127.0.0.1:14561 --dest 2=...

serves a recorded feed on the wall clock (the recording's first capture is played at start);
`--udp-in 5005` serves a live feed of CSV rows instead (see sitl.mocap.udp_source), and

    ultraswarm relay --mocap optitrack --host 10.0.0.5 --bodies bodies.toml --dest 1=...

reads a motion-capture system through libmotioncapture (extra `mocap`; also vicon, qualisys,
vrpn), with the bodies file naming each rigid body's vehicle and the arena frame
(sitl.mocap.bodies). Per vehicle the service measures the latency from a pose's capture stamp to
its ATT_POS_MOCAP leaving and the rate of poses sent, and prints them every --report-s and at the
end, with the bodies flagged (missing, unknown names, jumps).
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from sitl.mocap.bodies import BodiesError, BodyMonitor, load_bodies
from sitl.mocap.client import SYSTEMS, LibMotionCapture, connect_library, library_config
from sitl.mocap.recording import ReplayMocap
from sitl.mocap.relay import RelayConfig, TrackingRelay
from sitl.mocap.sample import MAX_VEHICLE_SYSID, MocapSource
from sitl.mocap.udp_source import UdpCsvMocap


class DatagramSocket(Protocol):
    def sendto(self, data: bytes, address: tuple[str, int], /) -> int: ...

    def close(self) -> None: ...


LATENCY_WINDOW = 10_000  # poses per vehicle kept for the latency figures


@dataclass(frozen=True)
class PoseLink:
    """One vehicle's figures: poses sent, their rate, capture-to-send latency (median, p95)."""

    sysid: int
    poses: int
    rate_hz: float
    latency_median_ms: float
    latency_p95_ms: float

    def line(self) -> str:
        return (
            f"vehicle {self.sysid}: {self.poses} poses, {self.rate_hz:.1f} Hz, latency "
            f"median {self.latency_median_ms:.2f} ms, p95 {self.latency_p95_ms:.2f} ms"
        )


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
        self._captures: dict[int, int] = {}
        self._latency_us: dict[int, deque[int]] = {}
        self._pose_times: dict[int, tuple[int, int, int]] = {}  # sysid -> first, last, count

    def step(self) -> int:
        """One tick at the clock's time; returns how many datagrams were sent."""
        sent = 0
        now_us = self.clock_us()
        packets = self.relay.tick(now_us)
        for sysid, capture_t_us in self.relay.pose_captures().items():
            if self._captures.get(sysid) != capture_t_us:
                self._captures[sysid] = capture_t_us
                lat = self._latency_us.setdefault(sysid, deque(maxlen=LATENCY_WINDOW))
                lat.append(now_us - capture_t_us)
                first, _last, count = self._pose_times.get(sysid, (now_us, now_us, 0))
                self._pose_times[sysid] = (first, now_us, count + 1)
        for dest, data in packets:
            try:
                self.sock.sendto(data, self.destinations[dest])
                sent += 1
            except OSError:
                # A vehicle that is down must not stop the relay serving the others.
                self.send_errors += 1
        self.sent += sent
        return sent

    def pose_links(self) -> list[PoseLink]:
        """Each served vehicle's pose figures so far."""
        out = []
        for sysid in sorted(self._pose_times):
            first, last, count = self._pose_times[sysid]
            lat_ms = np.array(self._latency_us[sysid], dtype=float) / 1000.0
            rate = (count - 1) / ((last - first) / 1e6) if count > 1 and last > first else 0.0
            out.append(
                PoseLink(
                    sysid,
                    count,
                    rate,
                    float(np.median(lat_ms)),
                    float(np.percentile(lat_ms, 95)),
                )
            )
        return out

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
        prog="ultraswarm relay",
        description="The UltraSwarm tracking relay over UDP, serving a recorded or a live feed.",
    )
    feed = parser.add_mutually_exclusive_group(required=True)
    feed.add_argument("--replay", help="recording to play (ultraswarm-mocap v1 CSV)")
    feed.add_argument(
        "--udp-in", type=int, metavar="PORT", help="receive live rows of the format on this port"
    )
    feed.add_argument(
        "--mocap", choices=SYSTEMS, help="read this motion-capture system (libmotioncapture)"
    )
    parser.add_argument("--host", help="--mocap: the mocap server's address")
    parser.add_argument(
        "--interface", help="--mocap optitrack: this host's address on the mocap network"
    )
    parser.add_argument("--bodies", help="--mocap: the bodies file (names, sysids, arena frame)")
    parser.add_argument(
        "--report-s", type=float, default=5.0, help="print per-vehicle figures this often"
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

    source: ReplayMocap | UdpCsvMocap | LibMotionCapture
    monitor: BodyMonitor | None = None
    if args.mocap is not None:
        if not args.host or not args.bodies:
            parser.error("--mocap needs --host and --bodies")
        try:
            bodies = load_bodies(args.bodies)
        except BodiesError as exc:
            print(f"ultraswarm relay: {exc}", file=sys.stderr)
            return 2
        options = {"interface_ip": args.interface} if args.interface else {}
        try:
            mocap = connect_library(args.mocap, library_config(args.mocap, args.host, **options))
        except RuntimeError as exc:
            print(f"ultraswarm relay: {exc}", file=sys.stderr)
            return 1
        live = LibMotionCapture(mocap, bodies, wall_clock_us)
        source, done, monitor = live, lambda: False, live.monitor
    elif args.replay is not None:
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
    next_report = [time.monotonic() + args.report_s]

    def report_due() -> bool:
        if time.monotonic() >= next_report[0]:
            next_report[0] += args.report_s
            print(report(service, monitor), flush=True)
        return bool(done())

    try:
        service.run(report_due)
    except KeyboardInterrupt:
        pass
    finally:
        service.close()
    print(report(service, monitor))
    print(f"sent {service.sent} datagrams, {service.send_errors} send errors")
    return 0


def report(service: RelayService, monitor: BodyMonitor | None) -> str:
    """The per-vehicle figures, and per body what the monitor flagged."""
    lines = [link.line() for link in service.pose_links()]
    if monitor is not None:
        for name, st in monitor.stats.items():
            lines.append(
                f"body {name}: {st.good} good ({st.rate_hz():.1f} Hz), {st.missing} missing, "
                f"{st.jumps} jumps, {st.settling} settling"
            )
        lines += [f"body {name}: not in the bodies file ({n} frames)"
                  for name, n in monitor.unknown.items()]  # fmt: skip
    return "\n".join(lines) if lines else "no poses yet"


if __name__ == "__main__":
    sys.exit(main())
