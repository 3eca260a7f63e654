"""SITL speed with the autopilots as processes against the autopilots in the world's process
(`ultraswarm sitl --in-process`), side by side in one run, and where the in-process time goes.

    .venv/bin/python bench/bench_in_process.py [--vehicles 1 10 50] [--sim-s 10] [--repeats 3]
        [--profile 10] [--baseline main] [--ours REF] [--modes processes in-process]

Each run, in a fresh process, is the SITL (sitl.launcher.Sitl, as `ultraswarm sitl --vehicles N
--speed max`) on free ports with the vehicles flying: a ground station scripted on simulated
time (sitl.scripted_gcs) arms them and sends them up to 1.5 m, so the flight control runs, the
same in both modes. Timed from the first lockstep frame (start-up excluded); RT factor = sim
seconds per wall second, medians of `--repeats`. With `--profile N` an in-process run of N
vehicles is profiled (cProfile) and its time split by part: the world (JSBSim and the sensor,
mocap and relay models), the estimator, the commander, the flight control, the MAVLink endpoint,
the HAL codec (frames carried as the wire would), sockets; built-in calls count for the part
that called them. With `--baseline REF` every run is also flown by that commit's tree (as
bench_autopilot.py prepares it), alternating, and ours is printed against it; `--ours REF` flies
that commit's tree as ours (the working tree may change while a long run goes on).
"""

from __future__ import annotations

import argparse
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from ultraswarm.sitl_process import free_port_block, free_udp_port

PARTS = (
    ("world: JSBSim", ("jsbsim", "/sitl/airframe.py")),
    ("world: sensors, mocap, relay, truth", ("/sitl/sensors/", "/sitl/mocap/", "/sitl/world.py",
                                             "/sitl/truth", "/sitl/crash.py")),
    ("estimator", ("/autopilot/estimation/", "filterpy")),
    ("commander, guidance, failsafes", ("/autopilot/commander", "/autopilot/guidance/",
                                        "/autopilot/failsafe", "/autopilot/prearm")),
    ("flight control", ("/autopilot/control/",)),
    ("MAVLink endpoint, telemetry", ("/autopilot/mavlink/",)),
    ("HAL codec, MAVLink packing", ("/autopilot/hal/", "pymavlink", "/dialect/",
                                    "/sitl/lockstep.py:sensors", "/sitl/lockstep.py:actuators")),
    ("flight logs", ("/autopilot/flightlog/",)),
    ("sockets", ("'_socket.socket' objects",)),
    ("vehicle step (glue)", ("/autopilot/vehicle.py", "/autopilot/runtime.py",
                             "/autopilot/step_record.py")),
    ("the loop (runner, lockstep, launcher)", ("/sitl/runner.py", "/sitl/lockstep.py",
                                                "/sitl/launcher.py", "/sitl/scripted_gcs.py")),
)  # fmt: skip


def fly(n: int, sim_s: float, in_process: bool, prof: str = "") -> float:
    """One flight in this process; its RT factor. prof: write a profile of the flight (the
    lockstep loop, not the start-up) there."""
    import cProfile

    from sitl.launcher import Sitl, SitlConfig
    from sitl.scenario import Scenario
    from sitl.scripted_gcs import ScriptedTakeoff

    with tempfile.TemporaryDirectory() as tmp:
        config = SitlConfig(
            scenario=Scenario().with_vehicles(n),
            gcs_ports=(free_udp_port(),),
            speed=None,
            log_dir=Path(tmp),
            hal_port_base=free_port_block(n),
            mavlink_port_base=free_port_block(n),
            until_s=sim_s,
            in_process=in_process,
        )
        profiler = cProfile.Profile() if prof else None
        with Sitl(config) as sitl:
            if profiler is not None:
                profiler.enable()
            result = sitl.run(on_frame=ScriptedTakeoff(alt_m=1.5))
            if profiler is not None:
                profiler.disable()
                profiler.dump_stats(prof)
    return result.sim_s / result.wall_s


def child(
    n: int, sim_s: float, in_process: bool, prof: Path | None = None, tree: Path | None = None
) -> float:
    """One flight in a fresh process, with tree's code (default ours); its RT factor."""
    args = [__file__, "--run", str(n), str(sim_s), "1" if in_process else "0", str(prof or "")]
    env = None if tree is None else {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=tree, env=env)
    if out.returncode != 0:
        sys.exit(f"a run of {n} ({tree or 'ours'}) failed:\n{out.stderr[-3000:]}")
    return float(out.stdout.strip().splitlines()[-1])


def _part(filename: str, name: str) -> str | None:
    where = f"{filename}:{name}"
    return next((p for p, marks in PARTS if any(m in where for m in marks)), None)


def profile(n: int, sim_s: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        prof = Path(tmp) / "run.prof"
        child(n, sim_s, True, prof)
        entries = pstats.Stats(str(prof)).stats  # type: ignore[attr-defined]
    # Self time per function, summed by part; a function of no part (numpy, math, rotations,
    # scipy) counts for the parts of its callers, in proportion to the time each call took.
    other = "other"
    totals = dict.fromkeys([p for p, _ in PARTS] + [other], 0.0)
    run_s = 0.0

    memo: dict[tuple[str, int, str], dict[str, float]] = {}

    def part_of(key: tuple[str, int, str]) -> dict[str, float]:
        if key in memo:
            return memo[key]
        filename, _line, name = key
        own = _part(filename, name)
        memo[key] = {own or other: 1.0}  # also what a recursive call through a cycle sees
        if own is not None:
            return memo[key]
        callers = entries[key][4]
        total = sum(c[2] for c in callers.values())
        if total > 0.0:
            shares: dict[str, float] = {}
            for caller, (_cc, _nc, tt, _ct) in callers.items():
                for part, w in part_of(caller).items():
                    shares[part] = shares.get(part, 0.0) + w * tt / total
            memo[key] = shares
        return memo[key]

    for key, (_cc, _nc, tottime, _ct, _callers) in entries.items():
        for part, w in part_of(key).items():
            totals[part] += w * tottime
        run_s += tottime
    frames = n * sim_s * 100
    print(f"\nwhere the time goes, in-process, {n} vehicles flying, {sim_s:g} s sim "
          f"(cProfile self time of the lockstep loop, {run_s:.1f} s in all)")  # fmt: skip
    for part, seconds in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {part:38s} {seconds:7.2f} s  {100 * seconds / run_s:5.1f} %  "
              f"{1e6 * seconds / frames:8.1f} µs per vehicle-frame")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--vehicles", type=int, nargs="+", default=[1, 10, 50])
    p.add_argument("--sim-s", type=float, default=10.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--profile", type=int, metavar="N", help="profile an in-process run of N")
    p.add_argument("--baseline", metavar="REF", help="also fly a baseline commit's tree")
    p.add_argument("--ours", metavar="REF", help="fly this commit's tree as ours (default: ours)")
    p.add_argument(
        "--modes",
        nargs="+",
        choices=("processes", "in-process"),
        default=["processes", "in-process"],
    )
    p.add_argument("--run", nargs=4, help=argparse.SUPPRESS)  # N SIM_S IN_PROCESS PROFILE
    args = p.parse_args()
    if args.run:  # one flight, in the child process
        n, sim_s, in_process, prof = args.run
        print(fly(int(n), float(sim_s), in_process == "1", prof))
        return
    modes = {"processes": False, "in-process": True}
    modes = {m: modes[m] for m in args.modes}
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_autopilot import baseline_tree

    trees: dict[str, Path | None] = {
        "ours": baseline_tree(args.ours, bytecode=False) if args.ours else None
    }
    if args.baseline:
        trees = {f"base {args.baseline}": baseline_tree(args.baseline, bytecode=False), **trees}
    print(
        f"SITL RT factor (sim s per wall s), medians of {args.repeats}, {args.sim_s:g} s sim each"
    )
    columns = [f"{t} {m}" for m in modes for t in trees]
    head = f"{'vehicles':>8} " + " ".join(f"{c:>20}" for c in columns)
    print(head + ("" if len(trees) == 1 else "   ours/base per mode"))
    for n in args.vehicles:
        runs: dict[str, list[float]] = {c: [] for c in columns}
        for _ in range(args.repeats):
            for m, in_process in modes.items():
                for t, tree in trees.items():
                    runs[f"{t} {m}"].append(child(n, args.sim_s, in_process, tree=tree))
        med = {c: statistics.median(v) for c, v in runs.items()}
        line = f"{n:>8} " + " ".join(f"{med[c]:>19.3f}x" for c in columns)
        if len(trees) > 1:
            base, ours = list(trees)
            line += "   " + " ".join(
                f"{med[f'{ours} {m}'] / med[f'{base} {m}']:.2f}x" for m in modes
            )
        elif len(modes) == 2:
            line += f"   in-process/processes {med['ours in-process'] / med['ours processes']:.2f}x"
        print(line, flush=True)
    if args.profile:
        profile(args.profile, args.sim_s)


if __name__ == "__main__":
    main()
