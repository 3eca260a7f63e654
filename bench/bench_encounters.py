"""Separation batches on the in-process world (figures, not tests): randomised encounters of
helicopters sent across each other's way, every one flown on JSBSim with the real autopilots
(sitl.world.World + sitl.lockstep.InProcessLockstep), judged on the truth, seeded.

    .venv/bin/python bench/bench_encounters.py crossings --count 200 [--seed S] [--faults]
    .venv/bin/python bench/bench_encounters.py encounters5 --count 200 [--workers N] [--resume]
    .venv/bin/python bench/bench_encounters.py time-lost sep_crossing sep_crossing_faults

crossings: two vehicles whose straight legs (2-3.5 m each way, at one height) cross near the
    arena centre at a random angle, the second leg starting up to 2 s after the first.
encounters5: five vehicles from random starts to random goals in a 2.5 m disc (goals may lie
    closer than the keep-out: whatever they are told).
time-lost: a scenario's vehicles fly their one-waypoint missions together, then each alone on
    the same world; the difference of arrival times is the time lost to avoidance.

Prints the distribution of the minimum distance (centre to centre) per encounter, the share
under 0.5 m and under the keep-out, the collisions (rotor discs touching), and writes
encounters.json and a histogram (min_distance.png) to --out. Progress: one line per encounter,
and each encounter's result in KIND.jsonl as it lands (a batch cut short keeps what it flew;
--resume flies the rest of the same stream).
--faults: 30 % of the neighbour lists lost, the rest 200 ms late.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.guidance.separation import SEPARATION_PARAMS
from autopilot.vehicle import Vehicle, VehicleConfig
from gcs import flock_metrics as fm
from sitl.crash import ROTOR_RADIUS_M
from sitl.lockstep import InProcessLockstep
from sitl.scenario import Scenario, VehicleSpec, load_scenario
from sitl.world import World

KEEP_OUT_M = SEPARATION_PARAMS.defaults()["SEP_KEEPOUT"]
ALT_M = 1.5
ARRIVED_M = 0.3
MIN_START_GAP_M = 1.5


@dataclass(frozen=True)
class Encounter:
    """Starts and goals (arena NED, on the floor / at ALT_M) and when each leg begins (s after
    every vehicle hovers)."""

    starts: tuple[tuple[float, float], ...]
    goals: tuple[tuple[float, float], ...]
    delays_s: tuple[float, ...]


@dataclass
class Flown:
    min_distance_m: float
    collisions: int
    arrival_s: list[float]  # from the vehicle's leg start; NaN: did not arrive
    sim_s: float


def _spread(rng: np.random.Generator, n: int, radius_m: float, gap_m: float) -> list[np.ndarray]:
    while True:
        pts = [rng.uniform(-radius_m, radius_m, 2) for _ in range(n * 4)]
        pts = [p for p in pts if np.hypot(*p) <= radius_m]
        chosen: list[np.ndarray] = []
        for p in pts:
            if all(np.linalg.norm(p - q) >= gap_m for q in chosen):
                chosen.append(p)
            if len(chosen) == n:
                return chosen


def crossing(rng: np.random.Generator) -> Encounter:
    centre = rng.uniform(-1.0, 1.0, 2)
    while True:
        a, b = rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi)
        ra, rb = rng.uniform(2.0, 3.5, 2)
        da, db = np.array([math.cos(a), math.sin(a)]), np.array([math.cos(b), math.sin(b)])
        if abs(math.remainder(a - b, 2 * math.pi)) < math.radians(30):
            continue  # nearly the same way: a chase, not a crossing
        sa, sb = centre - ra * da, centre - rb * db
        if np.linalg.norm(sa - sb) >= MIN_START_GAP_M:
            break
    ga, gb = centre + ra * da, centre + rb * db
    return Encounter(
        (tuple(sa), tuple(sb)), (tuple(ga), tuple(gb)), (0.0, float(rng.uniform(0.0, 2.0)))
    )


def encounter5(rng: np.random.Generator) -> Encounter:
    starts = _spread(rng, 5, 4.0, MIN_START_GAP_M)
    goals = [rng.uniform(-2.5, 2.5, 2) for _ in range(5)]
    goals = [g * min(1.0, 2.5 / max(np.hypot(*g), 1e-9)) for g in goals]
    return Encounter(tuple(tuple(s) for s in starts), tuple(tuple(g) for g in goals), (0.0,) * 5)


def fly(enc: Encounter, seed: int, faults: bool, timeout_s: float = 30.0) -> Flown:
    """Arm, take off, then send each vehicle to its goal after its delay; until all arrive (or
    timeout_s after the legs began)."""
    specs = tuple(
        VehicleSpec(i + 1, start_ned_m=(float(n), float(e), 0.0))
        for i, (n, e) in enumerate(enc.starts)
    )
    scenario = Scenario(name="encounter", seed=seed, vehicles=specs)
    if faults:
        scenario = dataclasses.replace(scenario, neighbor_loss=0.3, neighbor_delay_ms=200.0)
    world = World(scenario, None)
    ids = [s.sysid for s in specs]
    vehicles = {i: Vehicle(VehicleConfig(sysid=i)) for i in ids}
    link = InProcessLockstep(vehicles)
    goals = {i: np.array([g[0], g[1], -ALT_M]) for i, g in zip(ids, enc.goals, strict=True)}
    delays = dict(zip(ids, enc.delays_s, strict=True))
    phase, legs_t_us = "arm", 0
    sent: set[int] = set()
    arrival = {i: math.nan for i in ids}
    dmin, k, collisions = math.inf, 0, 0
    while True:
        link.send_mavlink(world.relay_packets())
        crashes = world.advance(link.exchange(world.sense()))
        collisions += sum(1 for e in crashes if e.kind == "collision") // 2
        t = world.t_us
        k += 1
        cmds = {i: v.commander for i, v in vehicles.items()}
        if phase == "arm" and k % 10 == 0:
            if all(c.arm(t).accepted for c in cmds.values()):
                for c in cmds.values():
                    c.takeoff(t, ALT_M)
                phase = "up"
        elif phase == "up" and all(c.status().mode.name == "HOLD" for c in cmds.values()):
            phase, legs_t_us = "legs", t
        if phase != "legs":
            if t > 30e6:
                raise RuntimeError("the vehicles did not take off")
            continue
        truths = world.truths()
        pos = np.array([truths[i].pos_ned_m for i in ids])
        dmin = min(dmin, float(fm.min_pairwise_distance(pos)))
        since_s = (t - legs_t_us) * 1e-6
        for i in ids:
            if i not in sent and since_s >= delays[i]:
                cmds[i].reposition(t, goals[i], None)
                sent.add(i)
            near = np.linalg.norm(truths[i].pos_ned_m - goals[i]) < ARRIVED_M
            if i in sent and math.isnan(arrival[i]) and near:
                arrival[i] = since_s - delays[i]
        if all(not math.isnan(a) for a in arrival.values()) or since_s > timeout_s:
            break
    return Flown(dmin, collisions, list(arrival.values()), (t - legs_t_us) * 1e-6)


def _progress(k: int, n: int, t0: float, f: Flown) -> None:
    el = time.monotonic() - t0
    eta = el / k * (n - k)
    print(
        f"[{k}/{n}] min {f.min_distance_m:.3f} m, collisions {f.collisions}, "
        f"arrived {sum(1 for a in f.arrival_s if not math.isnan(a))}/{len(f.arrival_s)}; "
        f"{el:.0f} s elapsed, ~{eta:.0f} s to go",
        flush=True,
    )


def summarise(name: str, flown: Sequence[Flown], out: Path) -> dict[str, object]:
    d = np.array([f.min_distance_m for f in flown])
    summary: dict[str, object] = {
        "batch": name,
        "encounters": len(flown),
        "min_distance_m": {
            "min": float(d.min()),
            "p5": float(np.percentile(d, 5)),
            "median": float(np.median(d)),
            "max": float(d.max()),
        },
        "share_under_0.5_m": float((d < 0.5).mean()),
        "share_under_keep_out": float((d < KEEP_OUT_M).mean()),
        "share_under_0.95_keep_out": float((d < 0.95 * KEEP_OUT_M).mean()),
        "collisions": int(sum(f.collisions for f in flown)),
        "all_arrived": int(sum(all(not math.isnan(a) for a in f.arrival_s) for f in flown)),
    }
    _plot(out / f"{name}_min_distance.png", d, name)
    return summary


def _plot(path: Path, d: np.ndarray, name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.hist(d, bins=40, color="tab:blue", alpha=0.8)
    ax.axvline(KEEP_OUT_M, color="tab:orange", ls="--", label="keep-out (1 m)")
    ax.axvline(0.5, color="tab:purple", ls="-.", label="0.5 m")
    ax.axvline(2 * ROTOR_RADIUS_M, color="tab:red", ls=":", label="rotor discs touch")
    ax.set_xlabel("minimum centre distance per encounter [m]")
    ax.set_ylabel("encounters")
    ax.set_title(f"{name}: {len(d)} encounters")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fly_one(job: tuple[Encounter, int, bool]) -> Flown:
    enc, seed, faults = job
    return fly(enc, seed, faults)


def batch(
    kind: str,
    count: int,
    seed: int,
    faults: bool,
    out: Path,
    workers: int = 1,
    resume: bool = False,
) -> dict[str, object]:
    """count encounters of a kind, drawn from one seeded stream before any is flown (so the
    figures do not depend on the number of worker processes). resume: keep the encounters
    KIND.jsonl in out already holds (a batch cut short) and fly only the rest."""
    make = {"crossings": crossing, "encounters5": encounter5}[kind]
    rng = np.random.default_rng(seed)
    jobs = [(make(rng), seed * 10_000 + k, faults) for k in range(1, count + 1)]
    name = kind + ("_faults" if faults else "")
    path = out / f"{name}.jsonl"
    encounters = _flown_before(path, jobs) if resume else []
    flown = [_as_flown(e) for e in encounters]
    t0 = time.monotonic()
    with path.open("a" if resume else "w") as lines, multiprocessing.Pool(workers) as pool:
        done = len(encounters)
        for k, f in enumerate(pool.imap(_fly_one, jobs[done:]), done + 1):
            flown.append(f)
            encounters.append({**dataclasses.asdict(jobs[k - 1][0]), **dataclasses.asdict(f)})
            lines.write(json.dumps(encounters[-1], default=float) + "\n")
            lines.flush()
            _progress(k - done, count - done, t0, f)
    summary = summarise(name, flown, out)
    (out / f"{name}.json").write_text(
        json.dumps({"summary": summary, "encounters": encounters}, indent=1, default=float)
    )
    return summary


def _flown_before(path: Path, jobs: Sequence[tuple[Encounter, int, bool]]) -> list[dict]:
    """The encounters a batch cut short flew, in order; refused when they are not the first
    ones of this stream (another seed or kind)."""
    if not path.exists():
        return []
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if len(records) > len(jobs):
        raise SystemExit(f"{path}: {len(records)} encounters flown, more than --count")
    for k, (r, (enc, _, _)) in enumerate(zip(records, jobs, strict=False), 1):
        if not np.allclose(r["starts"], enc.starts) or not np.allclose(r["goals"], enc.goals):
            raise SystemExit(f"{path}: encounter {k} is not this batch's (another seed or kind)")
    return records


def _as_flown(record: dict) -> Flown:
    return Flown(
        float(record["min_distance_m"]),
        int(record["collisions"]),
        [float(a) for a in record["arrival_s"]],
        float(record["sim_s"]),
    )


def time_lost(scenario_name: str, seed: int) -> dict[str, object]:
    """The scenario's one-waypoint missions flown together, then each vehicle alone."""
    sc = load_scenario(scenario_name)
    step = next(s for s in sc.flight["step"] if s.get("do") == "mission")
    missions = {int(i): m[-1] for i, m in step["missions"].items()}
    ids = [v.sysid for v in sc.vehicles]
    starts = tuple((v.start_ned_m[0], v.start_ned_m[1]) for v in sc.vehicles)
    goals = tuple((missions[i][0], missions[i][1]) for i in ids)
    faults = sc.neighbor_loss is not None
    together = fly(Encounter(starts, goals, (0.0,) * len(ids)), seed, faults, timeout_s=60.0)
    alone = [
        fly(Encounter((s,), (g,), (0.0,)), seed, faults, timeout_s=60.0).arrival_s[0]
        for s, g in zip(starts, goals, strict=True)
    ]
    lost = [a - b for a, b in zip(together.arrival_s, alone, strict=True)]
    return {
        "scenario": scenario_name,
        "min_distance_m": together.min_distance_m,
        "arrival_together_s": together.arrival_s,
        "arrival_alone_s": alone,
        "time_lost_s": lost,
        "mean_time_lost_s": statistics.fmean(lost),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("kind", choices=("crossings", "encounters5", "time-lost"))
    p.add_argument("scenarios", nargs="*", help="time-lost: scenario names")
    p.add_argument("--count", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--faults", action="store_true", help="30 %% neighbour loss, 200 ms delay")
    p.add_argument("--out", type=Path, default=Path("bench-out"))
    p.add_argument("--workers", type=int, default=1, help="processes flying encounters at once")
    p.add_argument(
        "--resume", action="store_true", help="keep what --out's KIND.jsonl holds, fly the rest"
    )
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.kind == "time-lost":
        results = [time_lost(name, args.seed) for name in args.scenarios]
        for r in results:
            print(json.dumps(r, default=float))
        (args.out / "time_lost.json").write_text(json.dumps(results, indent=1, default=float))
        return 0
    summary = batch(
        args.kind, args.count, args.seed, args.faults, args.out, args.workers, args.resume
    )
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
