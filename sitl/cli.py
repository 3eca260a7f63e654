"""`ultraswarm sitl`: the SITL world with N helicopters and their autopilot processes."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from sitl.ports import DEFAULT_GCS_PORTS, HAL_PORT_BASE, MAVLINK_PORT_BASE
from sitl.scenario import ScenarioError, load_scenario, shipped_scenarios


def _speed(text: str) -> float | None:
    if text in ("max", "fast"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"speed {text!r}: a factor like 1, 10, or 'max'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError("speed must be positive")
    return value


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"seed {text!r}: a whole number >= 0")
    return int(text)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ultraswarm sitl",
        description="Start the SITL world: N JSBSim coaxial helicopters, their sensors, the "
        "simulated motion-capture arena and tracking relay, and one autopilot process per "
        "helicopter (system ids 1..N), in lockstep. Ctrl-C stops everything.",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run every autopilot inside this process (through the vehicle step API) instead of "
        "one process each; each still speaks MAVLink on its own UDP port, and a seeded flight "
        "is the same as in process mode",
    )
    p.add_argument(
        "--vehicles",
        type=int,
        metavar="N",
        help="number of helicopters (default 1, or the scenario's)",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE|NAME",
        help=f"scenario TOML file or shipped name ({', '.join(shipped_scenarios())})",
    )
    p.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="X",
        help="sim seconds per wall second: 1 (default, real time), 10, or 'max'",
    )
    p.add_argument(
        "--gcs-port",
        type=int,
        action="append",
        metavar="PORT",
        help="UDP port every vehicle sends MAVLink to (repeatable; default 14550 and 14540)",
    )
    p.add_argument(
        "--log-dir",
        type=Path,
        metavar="DIR",
        help="write the truth log, events and autopilot flight logs here",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S sim seconds")
    p.add_argument(
        "--seed",
        type=_seed,
        metavar="N",
        help="replace the scenario's seed (airframe variants, sensor and mocap noise, link faults)",
    )
    p.add_argument(
        "--controller",
        type=Path,
        metavar="FILE",
        help="evolved controller file every autopilot flies (a scenario vehicle's own "
        "`controller` wins); refused files leave the baseline flying",
    )
    p.add_argument(
        "--hal-port-base",
        type=int,
        default=HAL_PORT_BASE,
        metavar="P",
        help=f"vehicle i's HAL port is P+i (default {HAL_PORT_BASE})",
    )
    p.add_argument(
        "--mavlink-port-base",
        type=int,
        default=MAVLINK_PORT_BASE,
        metavar="P",
        help=f"vehicle i's own MAVLink port is P+i (default {MAVLINK_PORT_BASE})",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    from sitl.launcher import AutopilotExited, Sitl, SitlConfig
    from sitl.lockstep import AutopilotNotAnswering
    from sitl.scenario import Scenario

    args = build_parser().parse_args(argv)
    try:
        scenario = load_scenario(args.scenario) if args.scenario else Scenario()
        if args.vehicles is not None:
            scenario = scenario.with_vehicles(args.vehicles)
        if args.seed is not None:
            scenario = dataclasses.replace(scenario, seed=args.seed)
    except ScenarioError as exc:
        print(f"ultraswarm sitl: {exc}", file=sys.stderr)
        return 2
    config = SitlConfig(
        scenario=scenario,
        gcs_ports=tuple(args.gcs_port or DEFAULT_GCS_PORTS),
        speed=args.speed,
        log_dir=args.log_dir,
        until_s=args.duration,
        hal_port_base=args.hal_port_base,
        mavlink_port_base=args.mavlink_port_base,
        controller=args.controller,
        in_process=args.in_process,
    )
    sitl = Sitl(config)
    print(sitl.describe(), flush=True)
    try:
        with sitl:
            result = sitl.run()
    except OSError as exc:
        print(f"ultraswarm sitl: {exc}", file=sys.stderr)
        return 2
    except (AutopilotExited, AutopilotNotAnswering) as exc:
        print(f"ultraswarm sitl: {exc}; every autopilot stopped", file=sys.stderr)
        return 1
    rtf = result.sim_s / result.wall_s if result.wall_s > 0 else float("nan")
    print(
        f"SITL stopped after {result.sim_s:.1f} s sim ({result.frames} frames, lockstep wall "
        f"{result.wall_s:.2f} s, {rtf:.2f}x real time); {len(result.crashes)} crash(es)",
        flush=True,
    )
    return 0
