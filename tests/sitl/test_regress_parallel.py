"""`ultraswarm regress -j 2` flies the same runs as `-j 1` and reaches the same verdicts; with
--seeds each run flies its own seed (the truth log says which) and has its own report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sitl.truth_log import read_truth_log
from ultraswarm.regress import main

pytestmark = pytest.mark.sitl

SEEDS = (1, 2)


def _verdicts(out: Path) -> dict[int, list[tuple[int, str, bool]]]:
    """Per seed: (vehicle, criterion, passed) as the report says, and the seed flown."""
    found = {}
    for seed in SEEDS:
        run = out / "hover" / f"seed-{seed}"
        header, _runs = read_truth_log(run / "sitl")
        assert header["seed"] == seed
        report = json.loads((run / "report.json").read_text())
        found[seed] = [(v["sysid"], v["kind"], v["passed"]) for v in report["criteria"]]
    return found


def test_two_jobs_give_the_verdicts_of_one(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    seeds = f"{SEEDS[0]}-{SEEDS[-1]}"
    one = main(["hover", "--seeds", seeds, "-j", "1", "--out", str(tmp_path / "j1")])
    two = main(["hover", "--seeds", seeds, "-j", "2", "--out", str(tmp_path / "j2")])
    printed = capsys.readouterr().out
    assert one == two == 0, printed
    serial, parallel = _verdicts(tmp_path / "j1"), _verdicts(tmp_path / "j2")
    assert serial == parallel
    assert all(v and all(passed for _s, _k, passed in v) for v in serial.values())
    assert printed.count("2 of 2 run(s) passed, 0 failed") == 2
