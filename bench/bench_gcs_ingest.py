"""How many telemetry messages per second the GCS ingests (and logs), against pymavlink's plain
receive loop, side by side in one run.

A sender process plays N vehicles, each on its own UDP port sending realistic telemetry (the
scripted peer's set: attitude, quaternion, local position, setpoint, outputs every tick; status,
global position, landed state, estimator, odometry every 10th) to one GCS port on loopback.

Two loads:
  blast   every vehicle's packets as fast as the sender can go: the receiver's ceiling
  paced   the contract's stream rates (20 Hz fast set, 2 Hz slow set, 1 Hz heartbeat), about
          110 messages/s per vehicle: can the receiver keep up with no drops?

Receivers:
  pymavlink   mavutil udpin connection, `recv_msg()` loop (the baseline)
  fleet       gcs.fleet.Fleet: parse, per-vehicle state, subscriptions
  fleet+log   Fleet plus SessionRecorder writing tlog and rerun .rrd; "logged/s" counts what the
              writer thread finished (the recorder drops, never blocks, when it falls behind)

Every receiver gets the same 4 MB socket receive buffer, so kernel drops compare fairly.
Prints the median of --trials runs and the ratio to pymavlink. Not a test: it reports speed.

--fanout N adds the request side: wall time for arm, a 6-item mission upload and a parameter
list to N scripted vehicles at once (gcs.scripted_peer, in this process), median of --trials.

    .venv/bin/python bench/bench_gcs_ingest.py [--trials 3] [--vehicles 10 50] [--fanout 50]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import dialect
from dialect import mavlink
from gcs.links import pack_message
from gcs.scripted_peer import telemetry_messages

RCVBUF_BYTES = 4 * 1024 * 1024
FAST_HZ = 20.0


def _vehicle_packets(sysid: int, ticks: int) -> list[tuple[float, bytes]]:
    """(send time offset s, packet) for one vehicle over `ticks` ticks at FAST_HZ."""
    mav = dialect.codec(sysid, 1)
    out = []
    for tick in range(ticks):
        t_s = tick / FAST_HZ
        if tick % int(FAST_HZ) == 0:
            hb = mav.heartbeat_encode(
                mavlink.MAV_TYPE_COAXIAL,
                mavlink.MAV_AUTOPILOT_GENERIC,
                mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                3 << 24 | 4 << 16,
                4,
            )
            out.append((t_s, pack_message(mav, hb)))
        for m in telemetry_messages(mav, 10.0 + t_s, sysid, tick):
            out.append((t_s, pack_message(mav, m)))
    return out


def _sender(port: int, n_vehicles: int, ticks: int, paced: bool, ready, go, done) -> None:
    socks = []
    schedule: list[tuple[float, int, bytes]] = []
    for i in range(n_vehicles):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
        # Vehicles are not in phase: spread their ticks over one period.
        offset = i / n_vehicles / FAST_HZ
        schedule += [(t + offset, i, pkt) for t, pkt in _vehicle_packets(i + 1, ticks)]
    schedule.sort(key=lambda e: e[0])
    ready.set()
    go.wait()
    target = ("127.0.0.1", port)
    t0 = time.perf_counter()
    for t_s, i, pkt in schedule:
        if paced:
            delay = t_s - (time.perf_counter() - t0)
            if delay > 0.0005:
                time.sleep(delay)
        socks[i].sendto(pkt, target)
    done.value = len(schedule)


@dataclass
class Trial:
    sent: int
    received: int
    logged: int
    seconds: float
    log_dropped: int = 0

    @property
    def rate(self) -> float:
        return self.received / self.seconds if self.seconds > 0 else 0.0

    @property
    def logged_rate(self) -> float:
        return self.logged / self.seconds if self.seconds > 0 else 0.0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run_trial(kind: str, n_vehicles: int, ticks: int, paced: bool, workdir: Path) -> Trial:
    port = _free_port()
    ctx = mp.get_context("spawn")
    ready, go, done = ctx.Event(), ctx.Event(), ctx.Value("i", 0)
    proc = ctx.Process(target=_sender, args=(port, n_vehicles, ticks, paced, ready, go, done))
    proc.start()
    ready.wait(120)
    if kind == "pymavlink":
        trial = _receive_pymavlink(port, proc, go, done)
    else:
        trial = _receive_fleet(port, proc, go, done, kind == "fleet+log", workdir)
    proc.join()
    return trial


def _receive_pymavlink(port: int, proc, go, done) -> Trial:
    conn = dialect.mavutil_connection(f"udpin:127.0.0.1:{port}", 246, 191)
    conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    received = 0
    first = last = None
    go.set()
    quiet_since = time.perf_counter()
    while True:
        msg = conn.recv_msg()
        now = time.perf_counter()
        if msg is None:
            if not proc.is_alive() and now - quiet_since > 0.5:
                break
            time.sleep(0.0005)
            continue
        quiet_since = now
        if msg.get_type() != "BAD_DATA":
            received += 1
            first = first or now
            last = now
    conn.close()
    return Trial(done.value, received, received, (last or 0) - (first or 0))


def _receive_fleet(port: int, proc, go, done, log: bool, workdir: Path) -> Trial:
    from gcs.fleet import Fleet
    from gcs.telemetry_log import SessionRecorder

    recorder = None
    if log:
        stamp = f"{time.monotonic_ns()}"
        recorder = SessionRecorder(workdir / f"{stamp}.tlog", workdir / f"{stamp}.rrd")
    fleet = Fleet([f"udpin:127.0.0.1:{port}"], recorder=recorder, heartbeat_hz=1.0)
    # Its udpin link asks for the same 4 MiB receive buffer (gcs/links.py) the baseline gets.
    fleet.start()
    go.set()
    first = last = None
    seen = 0
    quiet_since = time.perf_counter()
    while True:
        time.sleep(0.002)
        now = time.perf_counter()
        n = fleet.messages_received
        if recorder is not None:
            n = min(n, recorder.written + recorder.dropped)  # logged (or given up on) so far
        if n != seen:
            first = first or now
            last = now
            seen = n
            quiet_since = now
        elif not proc.is_alive() and now - quiet_since > 0.5:
            break
    fleet.close()
    received = fleet.messages_received
    logged, dropped = received, 0
    if recorder is not None:
        recorder.close()
        logged, dropped = recorder.written, recorder.dropped
    return Trial(done.value, received, logged, (last or 0) - (first or 0), dropped)


def _fanout(n: int, trials: int) -> None:
    from gcs.files import load_mission
    from gcs.fleet import Fleet
    from gcs.scripted_peer import PeerScript, ScriptedPeer

    fleet = Fleet(["udpin:127.0.0.1:0"], timeout_s=1.0).start()
    script = PeerScript(telemetry_hz=0.0, heartbeat_hz=2.0)  # quiet peers: time the requests
    gcs_addr = ("127.0.0.1", fleet.links[0].local_port)
    peers = [ScriptedPeer(i, gcs_addr, script).start() for i in range(1, n + 1)]
    try:
        heard = fleet.wait_for_vehicles(n, 20.0)
        items = load_mission(Path(__file__).resolve().parents[1] / "tests/data/gcs/square.plan")
        requests = {
            "arm": lambda: fleet.arm("all"),
            "mission upload (6 items)": lambda: fleet.mission_upload("all", items.items),
            "param list (3 params)": lambda: fleet.param_list("all"),
        }
        print(f"\nrequest fan-out to {len(heard)} scripted vehicles (median of {trials})")
        for name, request in requests.items():
            times, failed = [], 0
            for _ in range(trials):
                t0 = time.perf_counter()
                results = request()
                times.append(time.perf_counter() - t0)
                failed += sum(not r.ok for r in results.values())
            print(f"  {name:<26}{statistics.median(times) * 1000:8.1f} ms   failed {failed}")
    finally:
        for p in peers:
            p.stop()
        fleet.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--vehicles", type=int, nargs="+", default=[10, 50])
    parser.add_argument(
        "--blast-messages",
        type=int,
        default=30_000,
        help="about this many messages per blast trial",
    )
    parser.add_argument("--paced-seconds", type=float, default=3.0)
    parser.add_argument(
        "--fanout",
        type=int,
        default=0,
        metavar="N",
        help="also time requests to N scripted vehicles",
    )
    args = parser.parse_args(argv)
    kinds = ("pymavlink", "fleet", "fleet+log")
    per_tick = 5.75  # fast set 5 + slow set 5 every 10th + heartbeat every 20th
    with tempfile.TemporaryDirectory(prefix="bench_gcs_") as tmp:
        workdir = Path(tmp)
        print(
            f"{'load':<7}{'N':>4}  {'receiver':<10}{'sent':>8}{'recv':>8}{'drops':>7}"
            f"{'recv/s':>10}{'logged/s':>10}{'log drops':>10}{'ratio':>7}"
        )
        for load in ("blast", "paced"):
            for n in args.vehicles:
                if load == "blast":
                    ticks = max(20, int(args.blast_messages / (n * per_tick)))
                else:
                    ticks = int(args.paced_seconds * FAST_HZ)
                results: dict[str, list[Trial]] = {k: [] for k in kinds}
                for _ in range(args.trials):
                    for kind in kinds:  # interleaved, so drift hits every receiver alike
                        results[kind].append(_run_trial(kind, n, ticks, load == "paced", workdir))
                base = statistics.median(t.rate for t in results["pymavlink"])
                for kind in kinds:
                    ts = results[kind]
                    rate = statistics.median(t.rate for t in ts)
                    logged = statistics.median(t.logged_rate for t in ts)
                    sent = int(statistics.median(t.sent for t in ts))
                    recv = int(statistics.median(t.received for t in ts))
                    drops = int(statistics.median(t.sent - t.received for t in ts))
                    log_drops = int(statistics.median(t.log_dropped for t in ts))
                    ratio = rate / base if base else float("nan")
                    print(
                        f"{load:<7}{n:>4}  {kind:<10}{sent:>8}{recv:>8}{drops:>7}"
                        f"{rate:>10.0f}{logged:>10.0f}{log_drops:>10}{ratio:>7.2f}",
                        flush=True,
                    )
    print("medians of", args.trials, "trials; ratio = recv/s over pymavlink's recv/s")
    print("paced: recv/s is bounded by the offered load; what matters there is drops")
    if args.fanout:
        _fanout(args.fanout, args.trials)
    return 0


if __name__ == "__main__":
    sys.exit(main())
