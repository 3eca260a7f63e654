"""The neighbour path of one vehicle in a flock, ours against a baseline commit's, side by side:
per frame the commander's beliefs about every neighbour (prune, the fresh ones, their
predictions), per relay frame the table taking a neighbour list (8 entries a message).

    .venv/bin/python bench/bench_neighbors.py [--baseline main] [--neighbors 9 29 99]

Each tree in its own process (PYTHONPATH), its own code for the step the commander takes
(autopilot/commander/core.py _update_neighbors: the stacked beliefs where the tree has them,
the list of beliefs before); timeit, the best of 5 repeats of 500, in µs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import timeit
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def measure(counts: list[int]) -> dict[str, dict[str, float]]:
    """In this process's tree: {n: {"frame": µs, "arrival": µs}}."""
    return {str(n): _one(n) for n in counts}


def _one(n: int) -> dict[str, float]:
    import numpy as np

    from autopilot.commander.params import CommanderParams
    from autopilot.guidance import neighbor_belief
    from autopilot.guidance.neighbors import Neighbor, NeighborFrame, NeighborTable
    from autopilot.guidance.separation import SeparationConfig

    cfg = SeparationConfig.from_params(CommanderParams({}))
    table = NeighborTable()
    reports = tuple(
        Neighbor(k, 1_000_000, np.array([0.1 * k, 1.0, -1.5]), np.array([0.1, 0.0, 0.0]), 0.0)
        for k in range(2, n + 2)
    )
    parts = [NeighborFrame(1, 1, i // 8, reports[i : i + 8]) for i in range(0, n, 8)]
    stacked = hasattr(table, "fresh_stacked")
    t_us = 1_010_000

    def frame() -> object:
        table.prune(t_us, cfg.forget_s)
        if stacked:
            fresh = table.fresh_stacked(t_us, cfg.forget_s)
            return neighbor_belief.predict(fresh, t_us, cfg.belief)
        return neighbor_belief.beliefs(table.fresh(t_us, cfg.forget_s), t_us, cfg.belief)

    def arrival() -> None:
        for part in parts:
            table.add(part)
        frame()  # the first frame after it pays for the restacking

    arrival()
    us = {
        name: min(timeit.repeat(f, number=500, repeat=5)) / 500 * 1e6
        for name, f in (("frame", frame), ("arrival", arrival))
    }
    us["arrival"] -= us["frame"]
    return us


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--baseline", default="main", help="git commit to compare against")
    p.add_argument("--neighbors", type=int, nargs="+", default=[9, 29, 99])
    p.add_argument("--run", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.run:
        print(json.dumps(measure(args.neighbors)))
        return
    sys.path.insert(0, str(REPO / "bench"))
    from bench_autopilot import baseline_tree

    trees = {f"base {args.baseline}": baseline_tree(args.baseline, bytecode=False), "ours": REPO}
    figures = {}
    for label, tree in trees.items():
        cmd = [sys.executable, __file__, "--run", "--neighbors", *map(str, args.neighbors)]
        env = {**os.environ, "PYTHONPATH": str(tree)}
        out = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=True)
        figures[label] = json.loads(out.stdout)
    base, ours = figures[f"base {args.baseline}"], figures["ours"]
    print("µs per vehicle: the beliefs of a frame; a relay frame taken into the table")
    print(f"{'neighbours':>10} {'frame base':>11} {'ours':>8} {'ratio':>6}   "
          f"{'arrival base':>12} {'ours':>8} {'ratio':>6}")  # fmt: skip
    for n in map(str, args.neighbors):
        b, o = base[n], ours[n]
        fr, ar = o["frame"] / b["frame"], o["arrival"] / b["arrival"]
        print(f"{n:>10} {b['frame']:>11.1f} {o['frame']:>8.1f} {fr:>6.2f}   "
              f"{b['arrival']:>12.1f} {o['arrival']:>8.1f} {ar:>6.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
