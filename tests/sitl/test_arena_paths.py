"""The arena's paths flown in SITL, judged on the truth log: hover on mocap that went through
NatNet and libmotioncapture (in a network namespace of its own), and hover and mission through
the MCU firmware on a pty (shipped scenarios hover_serial and mission_serial, flown by
test_regression_scenarios)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from tests.netns import run_in_netns, why_unavailable

pytest.importorskip("motioncapture")
pytestmark = pytest.mark.sitl
REPO = Path(__file__).resolve().parents[2]
WHY = why_unavailable()


@pytest.mark.skipif(bool(WHY), reason=WHY)
def test_hover_on_natnet_mocap(tmp_path: Path) -> None:
    scenario = REPO / "tests/data/scenarios/hover_natnet.toml"
    result = run_in_netns(
        [sys.executable, "-m", "ultraswarm", "regress", str(scenario), "--out", str(tmp_path)],
        timeout_s=540,
        cwd=str(REPO),
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    report = json.loads((tmp_path / "hover_natnet" / "report.json").read_text())
    assert report["passed"], report
    print("\n" + "\n".join(line for line in result.stdout.splitlines() if "hold_error" in line))
