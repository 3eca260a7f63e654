"""A person at the ground station: `ultraswarm gcs` started as its own process, its interactive
shell typed into, flying one SITL helicopter through a .plan mission and landing it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sitl.truth_log import read_truth_log
from ultraswarm.sitl_process import running_sitl

pytestmark = pytest.mark.sitl

PLAN = Path(__file__).resolve().parents[1] / "data" / "gcs" / "arena_local.plan"
TYPED = [
    "wait vehicles 1 --timeout 30",
    "wait armable --timeout 30",
    "status",
    "arm",
    "takeoff 1.5",
    "wait altitude 1.4 --timeout 40",
    f"mission upload {PLAN}",
    "mission start",
    "wait mission-complete --timeout 120",
    "land",
    "wait disarmed --timeout 60",
    "quit",
]


def test_shell_flies_a_plan_mission(tmp_path: Path) -> None:
    with running_sitl(tmp_path, vehicles=1, speed="2") as sitl:
        gcs = subprocess.run(
            [
                sys.executable,
                "-m",
                "ultraswarm",
                "gcs",
                "-c",
                f"udpin:127.0.0.1:{sitl.gcs_port}",
                "--vehicles",
                "1",
                "--discover-timeout",
                "30",
                "--log-dir",
                str(tmp_path / "gcs"),
            ],
            input="\n".join(TYPED) + "\n",
            capture_output=True,
            text=True,
            timeout=400,
        )
    out = gcs.stdout + gcs.stderr
    assert gcs.returncode == 0, out
    for words in ("ACCEPTED", "REACHED"):
        assert words in out, out
    assert "TIMEOUT" not in out and "FAILED" not in out, out
    # What was flown: every waypoint of the plan passed within the paper's 1 ft.
    _, runs = read_truth_log(sitl.log_dir)
    run = runs[1]
    flown = np.column_stack([run["n"], run["e"], run["d"]])
    for wp in ((2.0, 0.0, -1.5), (3.0, 0.0, -2.0), (1.0, 0.0, -1.5), (0.0, 0.0, -1.5)):
        assert np.linalg.norm(flown - wp, axis=1).min() < 0.305, wp
    assert run["armed"][-1] == 0.0 and run["on_ground"][-1] == 1.0
    assert list((tmp_path / "gcs").glob("*.tlog")) and list((tmp_path / "gcs").glob("*.rrd"))
