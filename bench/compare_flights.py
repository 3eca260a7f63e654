"""Do two trees fly the same? Seeded flights, the autopilots in-process, flown by a baseline
commit's tree and by ours; their truth logs and every vehicle's flight logs compared bit for bit
(a speed change must not change a flight; where a float differs, this says where first).

    .venv/bin/python bench/compare_flights.py [--baseline main] [--scenarios sep_crossing ...]
        [--sim-s 25]

The ground station is scripted on simulated time (sitl.scripted_gcs: arm, take-off to 1.5 m),
and at 7 s sends every vehicle across the arena, to its start mirrored through the centre
(MAV_CMD_DO_REPOSITION in MAV_FRAME_LOCAL_NED, whole metres): the crossings bring the
separation filter and the neighbour beliefs into play. A regression run through the GCS library
cannot be compared so: its commands reach the vehicles at wall-clock instants. The baseline tree
is bench_autopilot.py's (git archive of the commit, its kernels compiled).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CROSS_AT_S = 7.0
ALT_M = 1.5


def fly(scenario_name: str, sim_s: float, log_dir: Path) -> None:
    """One flight with this process's tree (PYTHONPATH), logs to log_dir."""
    import dialect
    from dialect import mavlink
    from sitl.launcher import Sitl, SitlConfig
    from sitl.lockstep import Lockstep
    from sitl.scenario import load_scenario
    from sitl.scripted_gcs import GCS_COMPID, GCS_SYSID, ScriptedTakeoff
    from sitl.world import World
    from ultraswarm.sitl_process import free_port_block, free_udp_port

    scenario = load_scenario(scenario_name)
    n = len(scenario.vehicles)
    takeoff = ScriptedTakeoff(alt_m=ALT_M)
    mav = dialect.codec(GCS_SYSID, GCS_COMPID)
    cross_ms = round(CROSS_AT_S * 1000)

    def gcs(world: World, link: Lockstep) -> None:
        takeoff(world, link)
        if world.t_us // 1000 != cross_ms:
            return
        packets = []
        for k, sysid in enumerate(world.vehicles):
            north, east, _down = scenario.vehicles[k].start_ned_m
            msg = mav.command_int_encode(
                sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
                -1, 0, 0, float("nan"), round(-north), round(-east), -ALT_M,
            )  # fmt: skip
            packets.append((sysid, msg.pack(mav)))
        link.send_mavlink(packets)

    config = SitlConfig(
        scenario=scenario,
        gcs_ports=(free_udp_port(),),
        speed=None,
        log_dir=log_dir,
        hal_port_base=free_port_block(n),
        mavlink_port_base=free_port_block(n),
        until_s=sim_s,
        in_process=True,
    )
    with Sitl(config) as sitl:
        sitl.run(on_frame=gcs)


def first_difference(a: Path, b: Path) -> str:
    """'' when the truth logs are equal, else the first record (vehicle, time) that differs."""
    import numpy as np

    from sitl.truth_log import read_truth_log

    _, ra = read_truth_log(a)
    _, rb = read_truth_log(b)
    if sorted(ra) != sorted(rb):
        return f"vehicles {sorted(ra)} against {sorted(rb)}"
    where = []
    for sysid in sorted(ra):
        va, vb = ra[sysid], rb[sysid]
        rows = min(len(va["t_us"]), len(vb["t_us"]))
        first = rows if len(va["t_us"]) == len(vb["t_us"]) else rows - 1
        for key in va:
            x, y = np.asarray(va[key][:rows]), np.asarray(vb[key][:rows])
            same = (x == y) | (np.isnan(x) & np.isnan(y)) if x.dtype.kind == "f" else x == y
            same = same.reshape(rows, -1).all(axis=1)
            if not same.all():
                first = min(first, int(np.argmin(same)))
        if first < max(len(va["t_us"]), len(vb["t_us"])):
            where.append(f"vehicle {sysid} from t = {va['t_us'][min(first, rows - 1)] / 1e6:g} s")
    return "; ".join(where) or "records equal, files differ"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--baseline", default="main", help="git commit to compare against")
    p.add_argument("--scenarios", nargs="+", default=["sep_crossing", "sep_swap", "hover"])
    p.add_argument("--sim-s", type=float, default=25.0)
    p.add_argument("--run", nargs=3, help=argparse.SUPPRESS)  # SCENARIO SIM_S LOG_DIR
    args = p.parse_args()
    if args.run:
        fly(args.run[0], float(args.run[1]), Path(args.run[2]))
        return
    sys.path.insert(0, str(REPO / "bench"))
    from bench_autopilot import baseline_tree

    trees = {"baseline": baseline_tree(args.baseline, bytecode=False), "ours": REPO}
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            dirs = {}
            for label, tree in trees.items():
                dirs[label] = Path(tmp) / name / label
                subprocess.run(
                    [sys.executable, __file__, "--run", name, str(args.sim_s), str(dirs[label])],
                    cwd=tree,
                    env={**os.environ, "PYTHONPATH": str(tree)},
                    check=True,
                    stdout=subprocess.DEVNULL,
                )
            base, ours = dirs["baseline"], dirs["ours"]
            logs = sorted(p.relative_to(base) for p in base.rglob("*.usflog"))
            if logs != sorted(p.relative_to(ours) for p in ours.rglob("*.usflog")):
                verdict = "different flight logs"
            elif (base / "truth.bin").read_bytes() != (ours / "truth.bin").read_bytes():
                verdict = "truth logs differ: " + first_difference(
                    base / "truth.bin", ours / "truth.bin"
                )
            else:
                unequal = [
                    str(q) for q in logs if (base / q).read_bytes() != (ours / q).read_bytes()
                ]
                verdict = f"flight logs differ: {unequal}" if unequal else "identical"
            failed |= verdict != "identical"
            text = f"truth log and {len(logs)} flight logs {verdict}"
            print(f"{name:16} {args.sim_s:g} s sim: {text}", flush=True)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
