"""End-to-end real-time factor: the SITL world with N autopilot processes in lockstep (as fast as
possible, no GCS) against the world alone on the same scenario, side by side in one run.

    .venv/bin/python bench/bench_sitl_rtf.py [--vehicles 1 10] [--sim-s 20] [--repeats 3]

RT factor = sim seconds per wall second. The world-alone figure holds actuators at hover trim.
Autopilot start-up (process launch, imports, estimator alignment) is excluded: each run is timed
from the first lockstep frame, read from the SITL's own report line. Every run on free ports, so
it runs beside anything else flying.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_world import world_rate

from sitl.scenario import Scenario
from ultraswarm.sitl_process import free_port_block, free_udp_port


def sitl_rtf(n: int, sim_s: float) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            "-m",
            "ultraswarm",
            "sitl",
            "--vehicles",
            str(n),
            "--speed",
            "max",
            "--duration",
            str(sim_s),
            "--gcs-port",
            str(free_udp_port()),
            "--hal-port-base",
            str(free_port_block(n)),
            "--mavlink-port-base",
            str(free_port_block(n)),
            "--log-dir",
            tmp,
        ]
        t0 = time.monotonic()
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        wall = time.monotonic() - t0
    m = re.search(r"lockstep wall ([0-9.]+) s", out)
    return sim_s / (float(m.group(1)) if m else wall)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--vehicles", type=int, nargs="+", default=[1, 10])
    p.add_argument("--sim-s", type=float, default=20.0)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    scenario = Scenario()
    print(f"medians of {args.repeats}; {args.sim_s:g} s sim per run")
    print(f"{'vehicles':>8} {'world alone RT':>15} {'with autopilots RT':>19} {'ratio':>7}")
    for n in args.vehicles:
        alone = statistics.median(
            world_rate(n, 4.0, scenario) / (scenario.physics_hz * n) for _ in range(args.repeats)
        )
        full = statistics.median(sitl_rtf(n, args.sim_s) for _ in range(args.repeats))
        print(f"{n:>8} {alone:>14.1f}x {full:>18.2f}x {alone / full:>6.1f}x")


if __name__ == "__main__":
    main()
