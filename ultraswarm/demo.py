"""`ultraswarm demo`: three SITL helicopters, each flown through the GCS on a mission of its own
(written as a QGroundControl .plan file first, then uploaded from it), brought home and landed;
the session is logged to a tlog and a rerun recording, and a summary of what was flown is printed.

Vehicles fly in altitude layers 1 m apart and in lanes of their own, so their paths never cross.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from dialect import mavlink
from gcs.files import Mission, MissionItem, load_mission
from gcs.files.plan import format_plan
from gcs.fleet import Fleet
from gcs.telemetry_log import SessionRecorder
from sitl.scenario import load_scenario
from sitl.truth_log import read_events, read_truth_log
from ultraswarm.pilot import Pilot, PilotError
from ultraswarm.sitl_process import running_sitl

SCENARIO = "three"
LOOP_NE_M = ((2.5, 0.0), (2.5, 1.2), (-2.5, 1.2), (-2.5, 0.0))  # relative to the start point
FIRST_ALT_M, LAYER_M = 1.5, 1.0


def demo_missions(
    fleet: Fleet, starts: dict[int, tuple[float, float, float]], out: Path
) -> dict[int, Path]:
    """One .plan file per vehicle, in lat/lon through the vehicle's own geodetic origin."""
    plans = {}
    for k, (sysid, (n0, e0, _d0)) in enumerate(sorted(starts.items())):
        origin = fleet.state(sysid).origin
        if origin is None:
            raise PilotError(f"vehicle {sysid} has not sent GPS_GLOBAL_ORIGIN")
        alt = FIRST_ALT_M + LAYER_M * k
        side = -1.0 if e0 < 0 else 1.0  # lanes open away from the middle vehicle
        items = []
        for dn, de in LOOP_NE_M:
            lat, lon, _ = origin.to_geodetic((n0 + dn, e0 + side * de, -alt))
            items.append(
                MissionItem(
                    mavlink.MAV_CMD_NAV_WAYPOINT,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    (0.0, 0.0, 0.0, math.nan, lat, lon, alt),
                )
            )
        path = out / f"vehicle{sysid}.plan"
        path.write_text(format_plan(Mission(items)))
        plans[sysid] = path
    return plans


def fly_demo(
    fleet: Fleet, ids: list[int], starts: dict[int, tuple[float, float, float]], out: Path
) -> dict[int, list[tuple[float, float, float]]]:
    """Arm, take off into layers, fly each vehicle's .plan file, return home; the planned
    waypoints in arena NED."""
    pilot = Pilot(fleet, ids, say=lambda s: print(s, flush=True))
    pilot.fly([{"do": "arm", "timeout_s": 60}])
    alt = {sysid: FIRST_ALT_M + LAYER_M * k for k, sysid in enumerate(ids)}
    for sysid in ids:
        pilot.check(f"takeoff to {alt[sysid]} m", fleet.takeoff([sysid], alt[sysid]))
    pilot.wait_sim(
        lambda st: (
            st.rel_alt_m is not None
            and abs(st.rel_alt_m - alt[st.sysid]) < 0.1
            and st.mode_name == "HOLD"
        ),
        40.0,
        "every helicopter at its altitude",
    )
    planned: dict[int, list[tuple[float, float, float]]] = {}
    for sysid, path in demo_missions(fleet, starts, out).items():
        mission = load_mission(path)  # fly what the file says, as a user would
        state = fleet.state(sysid)
        origin, home = state.origin, state.home_ned_m
        if origin is None or home is None:
            raise PilotError(f"vehicle {sysid} has not sent its origin and home")
        planned[sysid] = []
        for it in mission.items:  # relative altitude: above home, where the vehicle armed
            north, east, _ = origin.to_ned(it.params[4], it.params[5], origin.alt_m)
            planned[sysid].append((north, east, home[2] - it.params[6]))
        pilot.check(f"mission upload {path.name}", fleet.mission_upload([sysid], mission.items))
        print(f"  uploaded {path}", flush=True)
    pilot.check("mission start", fleet.mission_start(ids))
    last = {i: len(planned[i]) - 1 for i in ids}
    pilot.wait_sim(lambda st: st.mission_reached_seq == last[st.sysid], 150.0, "missions flown")
    pilot.fly([{"do": "return", "timeout_s": 120}])
    return planned


def summarise(run_dir: Path, planned: dict[int, list[tuple[float, float, float]]]) -> str:
    _header, runs = read_truth_log(run_dir)
    events = read_events(run_dir)
    lines = ["", "What was flown (from the SITL truth log):"]
    for sysid, run in sorted(runs.items()):
        pos = np.column_stack([run["n"], run["e"], run["d"]])
        t = run["t_us"] / 1e6
        airborne = t[run["on_ground"] == 0.0]
        misses = [
            float(np.linalg.norm(pos - np.asarray(p), axis=1).min()) for p in planned.get(sysid, [])
        ]
        dist = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        lines.append(
            f"  vehicle {sysid}: airborne {airborne[-1] - airborne[0] if airborne.size else 0:.1f}"
            f" s, path {dist:.1f} m, max altitude {float(-run['d'].min()):.2f} m, waypoint misses "
            + ", ".join(f"{m:.3f}" for m in misses)
            + " m"
            + f", landed {'and disarmed' if run['armed'][-1] == 0 else 'but ARMED'}"
        )
    crashes = [e for e in events if e.get("event") == "crash"]
    lines.append(
        f"  crashes: {len(crashes)}"
        + "".join(f"\n    vehicle {e['sysid']}: {e['kind']} ({e['detail']})" for e in crashes)
    )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ultraswarm demo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, help="run directory (default runs/demo-<time>)")
    p.add_argument("--speed", default="1", help="sim speed: a factor (default 1) or 'max'")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    out: Path = args.out or Path("runs") / f"demo-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario(SCENARIO)
    starts = {v.sysid: v.start_ned_m for v in scenario.vehicles}
    ids = sorted(starts)
    tlog, rrd = out / "demo.tlog", out / "demo.rrd"
    print(f"UltraSwarm demo: {len(ids)} helicopters, run directory {out}", flush=True)
    wall0 = time.monotonic()
    error = ""
    planned: dict[int, list[tuple[float, float, float]]] = {}
    recorder = SessionRecorder(tlog, rrd)
    # The GCS binds its port before the vehicles exist, so nothing else can take it.
    fleet = Fleet(["udpin:127.0.0.1:0"], recorder=recorder, heartbeat_hz=2.0)
    port = fleet.links[0].local_port
    try:
        with fleet, running_sitl(out, scenario=SCENARIO, speed=args.speed, gcs_port=port):
            heard = fleet.wait_for_vehicles(len(ids), 60.0)
            print(f"GCS: heard vehicles {heard}", flush=True)
            if sorted(heard) != ids:
                raise PilotError(f"expected vehicles {ids}, heard {heard}")
            planned = fly_demo(fleet, ids, starts, out)
    except PilotError as exc:
        error = str(exc)
        print(f"demo flight aborted: {error}", file=sys.stderr, flush=True)
    finally:
        recorder.close()
    print(summarise(out / "sitl", planned))
    print(f"\nWall time {time.monotonic() - wall0:.0f} s. Files:")
    print(f"  tlog:        {tlog}  (mavlogdump.py {tlog}; MAVProxy, QGC)")
    print(f"  rerun:       {rrd}  (rerun {rrd})")
    print(f"  truth log:   {out / 'sitl' / 'truth.bin'}  (sitl.truth_log.read_truth_log)")
    print(f"  missions:    {', '.join(str(p) for p in sorted(out.glob('*.plan')))}")
    print(f"  autopilot flight logs: {out / 'sitl'}/vehicle*/")
    return 1 if error else 0
