"""The flight controller's cost per update, batched against the implementation before the batch
form, side by side on the same inputs.

    .venv/bin/python bench/bench_controller.py [--baseline REV] [--repeats 3] [--steps 1500]

The baseline is the source tree at REV (default 67f7714, main before the controller seam: one
CascadedPid per vehicle with the coaxial mixer inside it), unpacked with `git archive` into a
temporary directory; its autopilot runs in a subprocess, ours in another, in turns, `--repeats`
rounds each. Both step the same recorded inputs (navigation states and setpoints covering
position, velocity, stick, altitude-only, idle and saturating flight, generated here from a seed)
and report the CPU time (time.process_time_ns, so other load on a shared machine inflates it less
than wall time) per update: for N = 1, 10, 100 rows, the baseline steps N controllers one after
the other; ours steps one batch of N (and, for N = 1, also the single-vehicle call). Printed: the
median µs per step and per row, the ratio baseline / ours, and the largest difference between the
two implementations' actuator commands (the same law: rounding only).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BASELINE_REV = "67f7714"
SIZES = (1, 10, 100)

# Runs in a subprocess inside either source tree: steps the recorded inputs, prints JSON.
WORKER = r"""
import json, math, statistics, sys, time
import numpy as np
import autopilot.control as control
from autopilot.nav_state import NavState
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint

data = dict(np.load(sys.argv[1]))
sizes = json.loads(sys.argv[2])
batched = hasattr(control, "baseline_control")
registry = ParamRegistry(control.CONTROL_PARAMS)
steps = data["pos"].shape[0]


def setpoint(k, i):
    kind = int(data["kind"][k, i])
    v = data["sp"][k, i]
    nan3 = np.array([math.nan, math.nan, v[2]])
    if kind == 0:
        return Setpoint(pos_ned_m=v.copy(), yaw_rad=0.5)
    if kind == 1:
        return Setpoint(vel_ned_mps=v.copy(), yaw_rate_radps=0.3)
    if kind == 2:
        return Setpoint(roll_rad=0.1, pitch_rad=-0.2, thrust_frac=0.6, yaw_rate_radps=0.5)
    if kind == 3:
        return Setpoint(pos_ned_m=nan3, vel_ned_mps=np.array([math.nan, math.nan, 0.0]),
                        roll_rad=0.05, pitch_rad=0.0, yaw_rad=1.0)
    if kind == 4:
        return Setpoint(idle=True)
    return Setpoint(vel_ned_mps=3.0 * v, yaw_rad=-3.0)  # saturating


def nav(k, i):
    return NavState(int(data["t_us"][k]), data["pos"][k, i], data["vel"][k, i],
                    data["q"][k, i], data["euler"][k, i], data["omega"][k, i])


result = {"source": control.__file__}
for n in sizes:
    navs = [[nav(k, i) for i in range(n)] for k in range(steps)]
    sps = [[setpoint(k, i) for i in range(n)] for k in range(steps)]
    clock = time.process_time_ns
    out = np.empty((steps, n, 4))
    times = []
    if batched:
        from autopilot.control import NavBatch, SetpointBatch
        chain = control.baseline_control(registry, n)
        nb = [NavBatch.of(r) for r in navs]
        sb = [SetpointBatch.of(r) for r in sps]
        for k in range(steps):
            t0 = clock()
            m = chain.update_batch(sb[k], nb[k], 0.01)
            times.append(clock() - t0)
            out[k] = np.stack((m.motor_upper, m.motor_lower, m.servo_roll, m.servo_pitch), axis=1)
        if n == 1:
            single = control.baseline_control(registry)
            single_times = []
            for k in range(steps):
                t0 = clock()
                single.update(sps[k][0], navs[k][0], 0.01)
                single_times.append(clock() - t0)
            result["single"] = statistics.median(single_times[100:]) / 1e3
    else:
        ctls = [control.CascadedPid(registry) for _ in range(n)]
        for k in range(steps):
            t0 = clock()
            acts = [c.update(sps[k][i], navs[k][i], 0.01) for i, c in enumerate(ctls)]
            times.append(clock() - t0)
            out[k] = [(a.motor_upper, a.motor_lower, a.servo_roll, a.servo_pitch) for a in acts]
    result[str(n)] = statistics.median(times[100:]) / 1e3
    np.save(sys.argv[3] + f"_{n}.npy", out)
print(json.dumps(result))
"""


def make_inputs(path: Path, steps: int, n_max: int, seed: int) -> None:
    """Navigation states (smooth attitudes, random positions, velocities and rates) and a mix of
    setpoint kinds per row and step, saved as arrays for both workers."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * 0.01
    phase = rng.uniform(0.0, 2.0 * math.pi, n_max)
    roll = 0.2 * np.sin(0.7 * t[:, None] + phase) + 0.02 * rng.standard_normal((steps, n_max))
    pitch = 0.15 * np.cos(0.5 * t[:, None] + phase) + 0.02 * rng.standard_normal((steps, n_max))
    yaw = 3.0 * np.sin(0.1 * t[:, None] + phase)
    half = 0.5 * np.stack((roll, pitch, yaw))
    (cr, cp, cy), (sr, sp, sy) = np.cos(half), np.sin(half)
    q = np.stack((cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                  cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy), axis=-1)  # fmt: skip
    # The kind of setpoint changes every 2 s, differently per row; idle for short spells.
    kind = (np.arange(steps)[:, None] // 200 + np.arange(n_max)) % 6
    np.savez(
        path,
        t_us=(t * 1e6).astype(np.int64),
        pos=rng.standard_normal((steps, n_max, 3)),
        vel=0.5 * rng.standard_normal((steps, n_max, 3)),
        q=q,
        euler=np.stack((roll, pitch, yaw), axis=-1),
        omega=0.5 * rng.standard_normal((steps, n_max, 3)),
        sp=np.array([1.0, -2.0, -1.5]) + 0.1 * rng.standard_normal((steps, n_max, 3)),
        kind=kind,
    )


def unpack(rev: str, into: Path) -> Path:
    archive = into / "baseline.tar"
    with archive.open("wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=f, check=True)
    tree = into / "baseline"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


def run_worker(tree: Path, inputs: Path, out_prefix: Path) -> dict[str, float]:
    script = out_prefix.parent / "worker.py"
    script.write_text(WORKER)
    done = subprocess.run(
        [sys.executable, str(script), str(inputs), json.dumps(SIZES), str(out_prefix)],
        cwd=tree,
        env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(f"the worker in {tree} failed ({done.returncode}):\n{done.stderr}")
    result = dict(json.loads(done.stdout))
    source = Path(result.pop("source"))
    if tree.resolve() not in source.resolve().parents:
        raise RuntimeError(f"the worker for {tree} imported {source}")
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default=BASELINE_REV, help="git revision of the baseline")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        inputs = tmp / "inputs.npz"
        make_inputs(inputs, args.steps, max(SIZES), args.seed)
        baseline = unpack(args.baseline, tmp)
        runs: dict[str, list[dict[str, float]]] = {"baseline": [], "ours": []}
        for r in range(args.repeats):
            print(f"round {r + 1}/{args.repeats}", file=sys.stderr, flush=True)
            runs["baseline"].append(run_worker(baseline, inputs, tmp / "base"))
            runs["ours"].append(run_worker(ROOT, inputs, tmp / "ours"))
        print(
            f"controller update, median CPU µs over {args.repeats} rounds of {args.steps} steps "
            f"(baseline {args.baseline}: N CascadedPid one after the other; ours: one batch of N)"
        )
        med = {
            k: {key: statistics.median(r[key] for r in v) for key in v[0]} for k, v in runs.items()
        }
        for n in SIZES:
            b, o = med["baseline"][str(n)], med["ours"][str(n)]
            diff = np.abs(np.load(tmp / f"base_{n}.npy") - np.load(tmp / f"ours_{n}.npy")).max()
            print(
                f"  N = {n:3d}: baseline {b:8.1f} µs/step {b / n:7.1f} µs/row | ours {o:8.1f} "
                f"µs/step {o / n:7.1f} µs/row | {b / o:5.2f}x | max |Δ command| {diff:.1e}"
            )
        single = med["ours"]["single"]
        print(
            f"  single-vehicle call (chain.update, N = 1 view): {single:.1f} µs, "
            f"{med['baseline']['1'] / single:.2f}x the baseline's"
        )


if __name__ == "__main__":
    main()
