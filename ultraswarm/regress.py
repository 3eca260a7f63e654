"""`ultraswarm regress`: SITL regression runs.

Each scenario file (sitl/scenarios/*.toml with a [flight] section) is flown on a fresh SITL process
tree through the GCS library, faster than real time, then judged from the truth log; with
--in-process the autopilots run inside the SITL process (the same flights, one process). A report
per scenario (report.md, report.json, trajectory.png, velocity.png) goes under --out; the exit
code is non-zero when any criterion fails.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from gcs.fleet import Fleet
from sitl.scenario import ScenarioError, load_scenario, shipped_scenarios
from sitl.truth_log import read_events, read_truth_log
from ultraswarm.criteria import Flown, Verdict, judge
from ultraswarm.pilot import Pilot, PilotError
from ultraswarm.report import write_report
from ultraswarm.sitl_process import running_sitl

DISCOVERY_TIMEOUT_S = 60.0


@dataclass
class ScenarioOutcome:
    name: str
    passed: bool
    verdicts: list[Verdict]
    error: str
    report_dir: Path
    sim_s: float
    wall_s: float


def regression_scenarios() -> list[str]:
    """Shipped scenarios that have a flight to fly."""
    return [n for n in shipped_scenarios() if load_scenario(n).flight.get("step")]


def run_scenario(
    source: str | Path,
    out_dir: Path,
    *,
    speed: str | None = None,
    in_process: bool = False,
    params: Mapping[str, float] | None = None,
    say=print,
) -> ScenarioOutcome:
    """Fly one scenario on a fresh SITL (its autopilots as processes, or in_process in the
    world's process) and judge it; params: vehicle parameters set (PARAM_SET) before its first
    step."""
    scenario = load_scenario(source)
    report_dir = out_dir / scenario.name
    report_dir.mkdir(parents=True, exist_ok=True)
    flight = scenario.flight
    speed = speed or str(flight.get("speed", "max"))
    ids = [v.sysid for v in scenario.vehicles]
    error = ""
    wall0 = time.monotonic()
    # The GCS binds its port before the vehicles exist, so nothing else can take it. A scenario
    # flown through a faulty GCS link may ask for more resends ([flight] gcs_retries).
    fleet = Fleet(
        ["udpin:127.0.0.1:0"], heartbeat_hz=5.0, retries=int(flight.get("gcs_retries", 3))
    )
    port = fleet.links[0].local_port
    with (
        fleet,  # listening before the vehicles start
        running_sitl(
            report_dir,
            scenario=str(source),
            speed=speed,
            gcs_port=port,
            extra=["--in-process"] if in_process else None,
        ) as sitl,
    ):
        pilot = Pilot(fleet, ids, say=say)
        try:
            heard = fleet.wait_for_vehicles(len(ids), DISCOVERY_TIMEOUT_S)
            if sorted(heard) != sorted(ids):
                raise PilotError(f"heard vehicles {heard}, expected {ids}")
            settings = [{"do": "param", "name": n, "value": v} for n, v in (params or {}).items()]
            pilot.fly([*settings, *flight.get("step", [])])
        except PilotError as exc:
            error = str(exc)
            say(f"flight aborted: {error}")
        if sitl.process.poll() is not None and not error:
            error = f"SITL exited early ({sitl.process.returncode}): {sitl.output()[-500:]}"
    wall_s = time.monotonic() - wall0
    _header, runs = read_truth_log(report_dir / "sitl")
    events = read_events(report_dir / "sitl")
    sim_s = max((float(r["t_us"][-1]) / 1e6 for r in runs.values()), default=0.0)
    record = pilot.record
    verdicts: list[Verdict] = []
    for crit in scenario.criteria:
        for sysid in ids:
            try:
                verdicts.append(judge(crit, Flown(sysid, runs[sysid], runs, record, events)))
            except KeyError as exc:  # a window the aborted flight never reached
                verdicts.append(
                    Verdict(
                        sysid,
                        str(crit["kind"]),
                        False,
                        float("nan"),
                        float("nan"),
                        "",
                        f"not judged: {exc}",
                    )
                )
    passed = write_report(report_dir, scenario.name, verdicts, record, runs, error, wall_s, sim_s)
    return ScenarioOutcome(scenario.name, passed, verdicts, error, report_dir, sim_s, wall_s)


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        if sep and name:
            return name.strip(), float(value)
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, e.g. EKF_FORM=1")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ultraswarm regress",
        description="Fly SITL regression scenarios through the GCS, faster than real time, and "
        "write a report per scenario. With no scenario: every shipped one.",
    )
    p.add_argument(
        "scenarios",
        nargs="*",
        metavar="SCENARIO",
        help="scenario files or shipped names (default: all shipped with a flight)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("regress-reports"),
        help="where the reports go (default ./regress-reports)",
    )
    p.add_argument("--speed", help="override the scenario's speed: a factor or 'max'")
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run the autopilots inside the SITL process (ultraswarm sitl --in-process)",
    )
    p.add_argument(
        "--param",
        action="append",
        type=_param,
        default=[],
        metavar="NAME=VALUE",
        help="set a vehicle parameter before the flight (repeatable), e.g. EKF_FORM=1",
    )
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        for name in regression_scenarios():
            print(name)
        return 0
    try:
        names = args.scenarios or regression_scenarios()
        for n in names:
            load_scenario(n)
    except ScenarioError as exc:
        print(f"ultraswarm regress: {exc}", file=sys.stderr)
        return 2
    outcomes = []
    for k, name in enumerate(names, 1):
        print(f"[{k}/{len(names)}] {name}", flush=True)
        outcome = run_scenario(
            name, args.out, speed=args.speed, in_process=args.in_process, params=dict(args.param)
        )
        outcomes.append(outcome)
        for v in outcome.verdicts:
            print(f"  {v.line()}")
        print(
            f"  -> {'PASS' if outcome.passed else 'FAIL'} "
            f"({outcome.sim_s:.1f} s sim in {outcome.wall_s:.1f} s); "
            f"report {outcome.report_dir / 'report.md'}",
            flush=True,
        )
    failed = [o.name for o in outcomes if not o.passed]
    print(f"{len(outcomes) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0
