"""Every shipped regression scenario, flown on a real SITL process tree through the GCS library,
faster than real time, judged from the truth log (the same runs as `ultraswarm regress`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.rrd_files import verify
from ultraswarm.regress import regression_scenarios, run_scenario

pytestmark = pytest.mark.sitl


@pytest.mark.parametrize("name", regression_scenarios())
def test_scenario(name: str, tmp_path: Path) -> None:
    outcome = run_scenario(name, tmp_path, say=lambda _s: None)
    lines = "\n".join(v.line() for v in outcome.verdicts)
    # The GCS's session log lies beside the report, complete, whatever the verdict.
    assert (outcome.report_dir / "flight.tlog").stat().st_size > 0
    assert verify(outcome.report_dir / "flight.rrd") == ""
    assert "[flight.rrd](flight.rrd)" in (outcome.report_dir / "report.md").read_text()
    assert outcome.passed, f"{name}: {outcome.error}\n{lines}\nreport: {outcome.report_dir}"
