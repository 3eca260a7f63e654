"""Every filter core flies: the shipped `hover` with the square-root UKF and with the EKF, and
`mission` with the square-root UKF, chosen through EKF_FORM set over MAVLink before the flight
(`ultraswarm regress SCENARIO --param EKF_FORM=N`); the default UKF flies every scenario in
test_regression_scenarios.py. Each run is judged from the truth log by the scenario's own
criteria, plus the vehicle's STATUSTEXT naming the core and the flight log's EKF_FORM."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from autopilot.flightlog import read_flight_log
from ultraswarm.regress import run_scenario

pytestmark = pytest.mark.sitl

NAMES = {1: "SRUKF", 2: "EKF"}


@pytest.mark.parametrize(("scenario", "form"), [("hover", 1), ("hover", 2), ("mission", 1)])
def test_each_form_flies_the_regression_scenario(scenario: str, form: int, tmp_path: Path) -> None:
    shipped = (resources.files("sitl.scenarios") / f"{scenario}.toml").read_text()
    told = f'\n[[criterion]]\nkind = "statustext"\ncontains = "EKF: {NAMES[form]} "\nat_s = 0\n'
    path = tmp_path / f"{scenario}.toml"
    path.write_text(shipped + told)
    outcome = run_scenario(path, tmp_path / "out", params={"EKF_FORM": form}, say=lambda _s: None)
    lines = "\n".join(v.line() for v in outcome.verdicts)
    assert outcome.passed, f"{scenario} EKF_FORM={form}: {outcome.error}\n{lines}"
    assert any(v.kind.startswith("statustext") and v.passed for v in outcome.verdicts), lines
    [log_path] = (outcome.report_dir / "sitl" / "vehicle1").glob("*.usflog")
    assert read_flight_log(log_path).params["EKF_FORM"] == form
