"""`ultraswarm regress`: SITL regression runs.

Each scenario file (sitl/scenarios/*.toml with a [flight] section) is flown on a fresh SITL process
tree through the GCS library, faster than real time, then judged from the truth log; with
--in-process the autopilots run inside the SITL process (the same flights, one process). A report
per scenario (report.md, report.json, trajectory.png, velocity.png, distance.png for flocks) goes
under --out, beside the GCS's session log of the run (flight.tlog, flight.rrd: a failed run opens
in rerun); the exit code is non-zero when any scenario does not end as expected: a criterion
fails, or a negative control (`expect = "fail"` in [flight]) passes.

Many runs at once (ultraswarm.sweep): `-j N` flies N SITL process trees side by side, `--seeds
1-100` flies each scenario once per seed (the seed draws the airframe variants, the sensor and
mocap noise and the GCS-link faults: a Monte Carlo over them), `--ray ADDRESS` sends the runs to
a Ray cluster instead; one summary table follows, with every failed run and what failed.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from gcs.fleet import Fleet
from gcs.telemetry_log import SessionRecorder
from sitl.scenario import ScenarioError, load_scenario, shipped_scenarios
from sitl.truth_log import read_events, read_truth_log
from ultraswarm.criteria import Flown, Verdict, is_flock_kind, judge
from ultraswarm.pilot import Pilot, PilotError
from ultraswarm.report import write_report
from ultraswarm.sitl_process import running_sitl
from ultraswarm.sweep import Run, fly_all, parse_seeds, summary

DISCOVERY_TIMEOUT_S = 60.0
TLOG_NAME, RRD_NAME = "flight.tlog", "flight.rrd"


@dataclass
class ScenarioOutcome:
    name: str
    passed: bool
    verdicts: list[Verdict]
    error: str
    report_dir: Path
    sim_s: float
    wall_s: float
    expect_fail: bool = False  # a negative control: its criteria must fail

    @property
    def as_expected(self) -> bool:
        """Passed, or (a negative control) flown to the end and failed."""
        return (not self.passed and not self.error) if self.expect_fail else self.passed


def regression_scenarios() -> list[str]:
    """Shipped scenarios that have a flight to fly."""
    return [n for n in shipped_scenarios() if load_scenario(n).flight.get("step")]


def suite_scenarios() -> list[str]:
    """The regression scenarios the test suite flies: all but those marked `suite = false` in
    [flight] (long flocks whose wall time the suite cannot afford; `ultraswarm regress` flies
    them)."""
    return [n for n in regression_scenarios() if load_scenario(n).flight.get("suite", True)]


def run_scenario(
    source: str | Path,
    out_dir: Path,
    *,
    speed: str | None = None,
    in_process: bool = False,
    params: Mapping[str, float] | None = None,
    seed: int | None = None,
    say=print,
) -> ScenarioOutcome:
    """Fly one scenario on a fresh SITL (its autopilots as processes, or in_process in the
    world's process) and judge it; params: vehicle parameters set (PARAM_SET) before its first
    step."""
    scenario = load_scenario(source)
    report_dir = out_dir / scenario.name
    if seed is not None:  # the scenario's seed replaced (ultraswarm sitl --seed)
        report_dir = report_dir / f"seed-{seed}"
    report_dir.mkdir(parents=True, exist_ok=True)
    flight = scenario.flight
    speed = speed or str(flight.get("speed", "max"))
    ids = [v.sysid for v in scenario.vehicles]
    error = ""
    wall0 = time.monotonic()
    # The GCS binds its port before the vehicles exist, so nothing else can take it. A scenario
    # flown through a faulty GCS link may ask for more resends ([flight] gcs_retries).
    recorder = SessionRecorder(report_dir / TLOG_NAME, report_dir / RRD_NAME)
    fleet = Fleet(
        ["udpin:127.0.0.1:0"],
        heartbeat_hz=5.0,
        retries=int(flight.get("gcs_retries", 3)),
        recorder=recorder,
    )
    port = fleet.links[0].local_port
    with (
        recorder,  # closed last: everything the fleet heard is written
        fleet,  # listening before the vehicles start
        running_sitl(
            report_dir,
            scenario=str(source),
            speed=speed,
            gcs_port=port,
            extra=[
                *(["--in-process"] if in_process else []),
                *(["--seed", str(seed)] if seed is not None else []),
            ],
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
        for sysid in [0] if is_flock_kind(crit) else [int(i) for i in crit.get("vehicles", ids)]:
            try:
                run = runs[sysid] if sysid else {}
                verdicts.append(judge(crit, Flown(sysid, run, runs, record, events)))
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
    expect_fail = flight.get("expect") == "fail"
    return ScenarioOutcome(
        scenario.name, passed, verdicts, error, report_dir, sim_s, wall_s, expect_fail
    )


def fly_run(
    run: Run,
    out_dir: Path,
    *,
    speed: str | None = None,
    in_process: bool = False,
    params: Mapping[str, float] | None = None,
    quiet: bool = False,
) -> ScenarioOutcome:
    """run_scenario for one run of a sweep, in whatever process flies it: what goes wrong is its
    outcome (an error), never an exception that would end the other runs. quiet: no pilot
    chatter (parallel runs would interleave it; each report holds what happened)."""
    try:
        return run_scenario(
            run.scenario,
            out_dir,
            speed=speed,
            in_process=in_process,
            params=params,
            seed=run.seed,
            say=(lambda _s: None) if quiet else print,
        )
    except Exception as exc:
        name = Path(run.scenario).stem
        return ScenarioOutcome(name, False, [], f"{type(exc).__name__}: {exc}", out_dir, 0.0, 0.0)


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
    p.add_argument(
        "-j",
        "--jobs",
        type=_jobs,
        default=1,
        metavar="N",
        help="fly N runs at once, each its own SITL process tree (default 1)",
    )
    p.add_argument(
        "--seeds",
        type=_seeds,
        metavar="LIST",
        help="fly every scenario once per seed, e.g. 1-100 or 1-3,7 (replacing its own seed)",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="fly the runs as tasks on this Ray cluster (e.g. auto, ray://host:10001); "
        "needs the ray extra, and this project installed on the cluster's workers",
    )
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    return p


def _jobs(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"jobs {text!r}: a whole number >= 1")
    return int(text)


def _seeds(text: str) -> list[int]:
    try:
        return parse_seeds(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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
    runs = [Run(name, seed) for name in names for seed in (args.seeds or [None])]
    fly = functools.partial(
        fly_run,
        out_dir=args.out,
        speed=args.speed,
        in_process=args.in_process,
        params=dict(args.param),
        quiet=args.jobs > 1 or args.ray is not None,
    )
    done = 0

    def report(run: Run, outcome: ScenarioOutcome) -> None:
        nonlocal done
        done += 1
        print(f"[{done}/{len(runs)}] {run.label()}", flush=True)
        if outcome.error:
            print(f"  error: {outcome.error}")
        for v in outcome.verdicts:
            print(f"  {v.line()}")
        control = " (negative control: must fail)" if outcome.expect_fail else ""
        print(
            f"  -> {'PASS' if outcome.passed else 'FAIL'}{control} "
            f"({outcome.sim_s:.1f} s sim in {outcome.wall_s:.1f} s); "
            f"report {outcome.report_dir / 'report.md'}",
            flush=True,
        )

    try:
        outcomes = fly_all(runs, fly, jobs=args.jobs, ray_address=args.ray, on_done=report)
    except RuntimeError as exc:  # no Ray
        print(f"ultraswarm regress: {exc}", file=sys.stderr)
        return 2
    print()
    print(summary(runs, outcomes))
    # A negative control fails its criteria by design: the exit code asks for what was expected.
    unexpected = [o.name for o in outcomes if not o.as_expected]
    if any(o.expect_fail for o in outcomes):
        print(f"{len(outcomes) - len(unexpected)} as expected, {len(unexpected)} not")
    return 1 if unexpected else 0
