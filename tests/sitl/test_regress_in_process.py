"""`ultraswarm regress --in-process`: a regression scenario flown through the GCS library against
autopilots running inside the SITL process, judged from the truth log like process mode."""

from __future__ import annotations

from pathlib import Path

import pytest

from ultraswarm.regress import run_scenario

pytestmark = pytest.mark.sitl


def test_hover_regression_in_process(tmp_path: Path) -> None:
    outcome = run_scenario("hover", tmp_path, in_process=True, say=lambda _s: None)
    lines = "\n".join(v.line() for v in outcome.verdicts)
    assert outcome.passed, f"{outcome.error}\n{lines}\nreport: {outcome.report_dir}"
    assert "(autopilots in-process)" in (tmp_path / "hover" / "sitl" / "sitl.out").read_text()
