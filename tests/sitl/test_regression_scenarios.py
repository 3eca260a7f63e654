"""Every shipped regression scenario the suite can afford (all but `suite = false`), flown on a
real SITL process tree through the GCS library at its [flight] speed (most as fast as the machine
allows), judged from the truth log (the same runs as `ultraswarm regress`). A negative control
(`expect = "fail"` in [flight]) must fail its criteria: it shows they can."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.rrd_files import verify
from ultraswarm.regress import run_scenario, suite_scenarios

pytestmark = pytest.mark.sitl


@pytest.mark.parametrize("name", suite_scenarios())
def test_scenario(name: str, tmp_path: Path) -> None:
    outcome = run_scenario(name, tmp_path, say=lambda _s: None)
    lines = "\n".join(v.line() for v in outcome.verdicts)
    # The GCS's session log lies beside the report, complete, whatever the verdict.
    assert (outcome.report_dir / "flight.tlog").stat().st_size > 0
    assert verify(outcome.report_dir / "flight.rrd") == ""
    assert "[flight.rrd](flight.rrd)" in (outcome.report_dir / "report.md").read_text()
    where = f"{name}: {outcome.error}\n{lines}\nreport: {outcome.report_dir}"
    if outcome.expect_fail:
        assert not outcome.error and not outcome.passed, where  # flown to the end and failed
    else:
        assert outcome.passed, where
