"""Autopilot footprint: one autopilot process flown in lockstep by the SITL world, ours against a
baseline commit's autopilot, side by side in one run (issue 12 goal 1: <= 5 % of a core at real
time, RSS <= 100 MB, startup to the first answered HAL frame <= 0.5 s).

    .venv/bin/python bench/bench_autopilot.py [--baseline main] [--sim-s 10] [--repeats 3]
        [--speed 1|max] [--bytecode]

The baseline is the commit's tree (git archive into a temporary directory, kept for the next run),
prepared by its own `make compile` (its numba kernels, and whatever else it compiles); both
autopilots run under this interpreter, each from its own tree (PYTHONPATH and working
directory), against the same world, on free ports, alternating. Per run:

- startup: from the process launch to the first answered HAL frame (wall; the world resends
  frame 0 until the autopilot's HAL socket answers)
- CPU per sim s: the process's user + system time from the first answered frame to the end,
  per simulated second; at --speed 1 (real time) this is the share of one core
- RSS: the process's resident set at the end (VmRSS) and its peak (VmHWM)

The vehicle idles disarmed on the ground, as `ultraswarm sitl --vehicles 1` without a GCS does.
Bytecode: each tree as its `make compile` leaves it (this environment sets PYTHONDONTWRITEBYTECODE,
so a module without a .pyc is compiled at every start; `make compile` writes the autopilot's since
this bench was written); --bytecode compiles both trees' first, as an installed package would be.
--without-numba adds our autopilot with the numpy filter forms (numba unimportable).
"""

from __future__ import annotations

import argparse
import compileall
import os
import socket
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from sitl.lockstep import UdpLockstep
from sitl.runner import run_lockstep
from sitl.scenario import Scenario
from sitl.world import World
from ultraswarm.sitl_process import free_udp_port

REPO = Path(__file__).resolve().parent.parent
CLOCK_TICKS_S = os.sysconf("SC_CLK_TCK")
BYTECODE_DIRS = ("autopilot", "dialect", "flightcore")


@dataclass(frozen=True)
class Footprint:
    startup_s: float
    cpu_per_sim_s: float
    rss_mb: float
    peak_rss_mb: float


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (/proc/PID/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_S


def memory_mb(pid: int) -> tuple[float, float]:
    """(VmRSS, VmHWM) of a process in MB."""
    values = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, rest = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            values[key] = int(rest.split()[0]) / 1024
    return values["VmRSS"], values["VmHWM"]


# The autopilot as `python -m autopilot.cli`, with numba made unimportable: the numpy filter forms
# fly, as where the compiler is absent (what the compiled estimator costs in RSS and startup).
WITHOUT_NUMBA = (
    "import runpy, sys; sys.modules['numba'] = None; "
    "runpy.run_module('autopilot.cli', run_name='__main__', alter_sys=True)"
)


def fly_once(tree: Path, sim_s: float, speed: float | None, numba: bool = True) -> Footprint:
    ports: set[int] = set()
    while len(ports) < 3:  # three distinct ones
        ports.add(free_udp_port())
    hal_port, mavlink_port, gcs_port = sorted(ports)
    # A GCS port that exists (never read: the kernel drops what overflows), so sends do not fail.
    gcs_sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs_sink.bind(("127.0.0.1", gcs_port))
    cmd = [
        sys.executable,
        *(("-m", "autopilot.cli") if numba else ("-c", WITHOUT_NUMBA)),
        "--sysid",
        "1",
        "--hal",
        f"udp:127.0.0.1:{hal_port}",
        "--mavlink-port",
        str(mavlink_port),
        "--gcs",
        f"127.0.0.1:{gcs_port}",
    ]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    world = World(Scenario())
    link = UdpLockstep({1: hal_port}, {1: mavlink_port}, resend_s=0.005)
    first: dict[str, float] = {}

    def on_frame(_world: World) -> None:
        if not first:
            first["wall_s"] = time.monotonic()
            first["cpu_s"] = cpu_s(proc.pid)

    launched_s = time.monotonic()
    proc = subprocess.Popen(
        cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        run_lockstep(world, link, until_t_us=int(sim_s * 1e6), speed=speed, on_frame=on_frame)
        cpu = cpu_s(proc.pid) - first["cpu_s"]
        rss, peak = memory_mb(proc.pid)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        link.close()
        world.close("bench")
        gcs_sink.close()
    return Footprint(first["wall_s"] - launched_s, cpu / sim_s, rss, peak)


def baseline_tree(ref: str, bytecode: bool) -> Path:
    """The commit's files (git archive), prepared as that commit's `make compile` leaves them
    (run with this interpreter: its estimator kernels, and whatever else it compiles); kept in
    the temporary directory for the next run, apart for --bytecode (compiling the kernels takes
    minutes on a loaded machine)."""
    sha = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--verify", f"{ref}^{{commit}}"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    suffix = "-bytecode" if bytecode else ""
    tree = Path(tempfile.gettempdir()) / f"ultraswarm-bench-autopilot-{sha[:12]}{suffix}"
    ready = tree / ".bench-ready"
    if ready.exists():
        return tree
    tree.mkdir(exist_ok=True)
    archive = tree / "tree.tar"
    subprocess.run(
        ["git", "-C", str(REPO), "archive", "--format=tar", "-o", str(archive), sha], check=True
    )
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    archive.unlink()
    # Its setup stamp, newer than its pyproject.toml (archived with the commit's time), so that
    # make runs only the compile steps, with this interpreter.
    stamp = tree / ".bench-stamp"
    stamp.touch()
    subprocess.run(
        [
            "make",
            "-C",
            str(tree),
            "compile",
            f"BIN={Path(sys.executable).parent}",
            f"STAMP={stamp}",
        ],
        env={**os.environ, "PYTHONPATH": str(tree)},
        check=False,  # a failed kernel compile: the numpy forms fly there, that tree's behaviour
    )
    if bytecode:
        for d in BYTECODE_DIRS:
            compileall.compile_dir(tree / d, quiet=1)
    ready.touch()
    return tree


def has_dialect_bytecode(tree: Path) -> bool:
    return any((tree / "dialect" / "generated" / "__pycache__").glob("ultraswarm.*.pyc"))


def which_autopilot(tree: Path) -> str:
    out = subprocess.run(
        [sys.executable, "-c", "import autopilot; print(autopilot.__file__)"],
        cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout.strip()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--baseline", default="main", help="git commit to compare against")
    p.add_argument("--sim-s", type=float, default=10.0, help="simulated seconds per run")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--speed", default="1", help="sim seconds per wall second, or 'max'")
    p.add_argument("--bytecode", action="store_true", help="compile both trees' bytecode first")
    p.add_argument(
        "--without-numba",
        action="store_true",
        help="also fly ours with numba unimportable (the numpy filter forms)",
    )
    args = p.parse_args()
    speed = None if args.speed == "max" else float(args.speed)
    trees = {f"baseline {args.baseline}": baseline_tree(args.baseline, args.bytecode), "ours": REPO}
    if args.bytecode:
        for d in BYTECODE_DIRS:
            compileall.compile_dir(REPO / d, quiet=1)
    for name, tree in trees.items():
        print(f"{name}: {which_autopilot(tree)}, dialect bytecode: {has_dialect_bytecode(tree)}")
    flights = {name: (tree, True) for name, tree in trees.items()}
    if args.without_numba:
        flights["ours, numpy filter"] = (REPO, False)
    runs: dict[str, list[Footprint]] = {name: [] for name in flights}
    for i in range(args.repeats):
        for name, (tree, numba) in flights.items():
            runs[name].append(fly_once(tree, args.sim_s, speed, numba))
            print(f"  run {i + 1}/{args.repeats} {name}: {runs[name][-1]}", flush=True)
    speed_text = "as fast as possible" if speed is None else f"speed {speed:g}"
    print(
        f"\none vehicle, disarmed on the ground, {args.sim_s:g} s sim per run, {speed_text}, "
        f"{'bytecode compiled first' if args.bytecode else 'bytecode as each setup leaves it'}; "
        f"medians of {args.repeats}"
    )
    print(f"{'':24} {'startup s':>10} {'CPU s/sim s':>12} {'RSS MB':>8} {'peak RSS MB':>12}")
    medians = {}
    for name, fps in runs.items():
        med = Footprint(
            *(statistics.median(getattr(f, k) for f in fps) for k in Footprint.__annotations__)
        )
        medians[name] = med
        print(
            f"{name:24} {med.startup_s:>10.3f} {med.cpu_per_sim_s:>12.3f} {med.rss_mb:>8.1f} "
            f"{med.peak_rss_mb:>12.1f}"
        )
    base, ours = medians[f"baseline {args.baseline}"], medians["ours"]
    print(
        f"{'ours / baseline':24} {ours.startup_s / base.startup_s:>10.2f} "
        f"{ours.cpu_per_sim_s / base.cpu_per_sim_s:>12.2f} {ours.rss_mb / base.rss_mb:>8.2f} "
        f"{ours.peak_rss_mb / base.peak_rss_mb:>12.2f}"
    )
    # The load of a shared machine drifts over a run; each ours run is flown right after its
    # baseline run, so the median of the pairs' ratios is the steadier figure.
    pairs = list(zip(runs[f"baseline {args.baseline}"], runs["ours"], strict=True))
    paired = [
        statistics.median(getattr(o, k) / getattr(b, k) for b, o in pairs)
        for k in ("startup_s", "cpu_per_sim_s", "rss_mb", "peak_rss_mb")
    ]
    print(f"{'(median of paired runs)':24} " + " ".join(
        f"{r:>{w}.2f}" for r, w in zip(paired, (10, 12, 8, 12), strict=True)
    ))  # fmt: skip
    print(f"{'goal':24} {'<= 0.5':>10} {'<= 0.05':>12} {'<= 100':>8}")


if __name__ == "__main__":
    main()
