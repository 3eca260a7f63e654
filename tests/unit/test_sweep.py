"""Regression sweeps: seeds parsed, runs flown in parallel worker processes in the order given,
one summary with the failures listed (the flights themselves: tests/sitl/test_regress_parallel)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import pytest

from ultraswarm.criteria import Verdict
from ultraswarm.sweep import Run, fly_all, parse_seeds, summary

pytestmark = pytest.mark.unit


@dataclass
class FakeOutcome:
    name: str
    passed: bool
    error: str = ""
    sim_s: float = 10.0
    wall_s: float = 2.0
    verdicts: list[Verdict] = field(default_factory=list)
    pid: int = 0


def fake_fly(run: Run) -> FakeOutcome:
    """Odd seeds fail one criterion; the worker's pid is kept to see the runs spread."""
    failed = run.seed is not None and run.seed % 2 == 1
    verdicts = [Verdict(1, "hover_error", not failed, 0.2 if failed else 0.05, 0.1, "m")]
    return FakeOutcome(run.scenario, not failed, verdicts=verdicts, pid=os.getpid())


@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("7", [7]),
        ("1-4", [1, 2, 3, 4]),
        ("1-3,10,20-21", [1, 2, 3, 10, 20, 21]),
        ("2,1-3", [2, 1, 3]),
    ],
)
def test_seeds_are_parsed_in_order_each_once(text: str, seeds: list[int]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-1", "1-", "-3", "1,,2", "1.5"])
def test_bad_seeds_are_refused_naming_the_part(text: str) -> None:
    with pytest.raises(ValueError, match="seeds"):
        parse_seeds(text)


def test_parallel_runs_come_back_in_order_from_several_workers() -> None:
    runs = [Run("hover", s) for s in range(8)]
    seen: list[Run] = []
    outcomes = fly_all(runs, fake_fly, jobs=2, on_done=lambda r, _o: seen.append(r))
    assert [o.passed for o in outcomes] == [s % 2 == 0 for s in range(8)]
    assert sorted(seen, key=lambda r: r.seed or 0) == runs
    pids = {o.pid for o in outcomes}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


def test_one_job_flies_in_this_process() -> None:
    outcomes = fly_all([Run("hover", 2)], fake_fly, jobs=1)
    assert outcomes[0].pid == os.getpid()


def test_zero_jobs_is_refused() -> None:
    with pytest.raises(ValueError, match="jobs"):
        fly_all([Run("hover")], fake_fly, jobs=0)


def test_summary_counts_per_scenario_and_lists_each_failure() -> None:
    runs = [Run("hover", 1), Run("hover", 2), Run("mission", 4)]
    outcomes = [fake_fly(r) for r in runs]
    outcomes[2] = FakeOutcome("mission", False, error="flight aborted: no ack", sim_s=math.nan)
    text = summary(runs, outcomes)
    lines = text.splitlines()
    assert lines[1].split()[:4] == ["hover", "2", "1", "1"]
    assert lines[2].split()[:4] == ["mission", "1", "0", "1"]
    assert "1 of 3 run(s) passed, 2 failed" in text
    assert "FAILED hover seed 1" in text and "FAIL vehicle 1 hover_error" in text
    assert "FAILED mission seed 4\n  error: flight aborted: no ack" in text
    assert "FAILED hover seed 2" not in text
