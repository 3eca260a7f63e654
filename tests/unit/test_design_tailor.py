"""The tailoring table's bookkeeping (design/tailor.py): cell scores, the diagonal against the
off-diagonal per helicopter, crashes, and a run that resumes what is on disk. The design chain
and the JSBSim flights are replaced by stand-ins here (they are tested on their own:
tests/sitl/test_design_end_to_end.py); what is tested is what the table makes of them."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from autopilot.control.neural import ControllerFile, NetworkLayout, NeuralNetwork
from design.tailor import TailorConfig, parse_variants, run_tailor, tailoring_table

pytestmark = pytest.mark.unit

INF = -math.inf  # a flight that did not run its N steps


def _cell(fitness: list[float], crashes: int = 0) -> dict[str, Any]:
    return {"fitness_per_instance": fitness, "crashes": crashes}


def test_velocity_table_by_hand() -> None:
    # Velocity task: fitness = -eq. 2 per instance; lower eq. 2 is better.
    cells = {
        ("v1", 1): _cell([-0.01, -0.03]),  # own on 1: 0.02
        ("v2", 1): _cell([-0.05, -0.05]),  # 0.05
        ("v1", 2): _cell([-0.04, INF], crashes=1),  # 0.04 over the one that finished
        ("v2", 2): _cell([-0.02, -0.06]),  # own on 2: 0.04
        ("pid", 1): _cell([-0.03, -0.03]),
        ("pid", 2): _cell([-0.03, -0.03]),
    }
    t = tailoring_table("velocity", (1, 2), cells)
    assert t["table"]["v1"]["2"]["score"] == pytest.approx(0.04)
    assert t["table"]["v1"]["2"]["incomplete"] == 1 and t["table"]["v1"]["2"]["crashes"] == 1
    assert t["table"]["v1"]["2"]["per_instance"] == [pytest.approx(0.04), None]
    c1, c2 = t["columns"]["1"], t["columns"]["2"]
    assert c1["own"] == pytest.approx(0.02) and c1["others_mean"] == pytest.approx(0.05)
    assert c1["own_better_than_others_mean"] and c1["own_rank"] == 1
    assert c1["pid"] == pytest.approx(0.03)
    # On v2 the own controller (0.04) ties v1's (0.04): not better, still first (no one beats it).
    assert c2["own_minus_others"] == pytest.approx(0.0)
    assert not c2["own_better_than_others_mean"] and c2["own_rank"] == 1
    assert t["diagonal_mean"] == pytest.approx(0.03)
    assert t["off_diagonal_mean"] == pytest.approx(0.045)
    assert (t["crashes_diagonal"], t["crashes_off_diagonal"]) == (0, 1)
    assert t["columns_own_better"] == 1 and t["columns_own_best"] == 2
    # Double-centred [[0.02, 0.04], [0.05, 0.04]]: -0.0075 on the diagonal, +0.0075 off it.
    assert t["interaction_diagonal"] == [pytest.approx(-0.0075), pytest.approx(-0.0075)]
    assert t["interaction_off_diagonal_rms"] == pytest.approx(0.0075)


def test_waypoint_table_is_maximised() -> None:
    cells = {
        ("v3", 3): _cell([0.40]),
        ("v4", 3): _cell([0.50]),
        ("v3", 4): _cell([0.20]),
        ("v4", 4): _cell([0.30]),
    }
    t = tailoring_table("waypoint", (3, 4), cells)
    assert "pid" not in t["table"]
    assert (
        t["columns"]["3"]["own_rank"] == 2 and not t["columns"]["3"]["own_better_than_others_mean"]
    )
    assert t["columns"]["4"]["own_rank"] == 1 and t["columns"]["4"][
        "own_minus_others"
    ] == pytest.approx(0.1)


def test_parse_variants_and_refusals() -> None:
    assert parse_variants("1-5") == (1, 2, 3, 4, 5)
    assert parse_variants("1-3,7") == (1, 2, 3, 7)
    with pytest.raises(ValueError, match="--variants"):
        parse_variants("one")
    with pytest.raises(ValueError, match="two or more"):
        TailorConfig((1,))
    with pytest.raises(ValueError, match="two or more"):
        TailorConfig((2, 2))
    with pytest.raises(ValueError, match="task"):
        TailorConfig((1, 2), task="hover")


class _StandIns:
    """A design step that makes a distinct controller per variant and a flight that scores by
    (designed-for, flown-on), counting the calls."""

    def __init__(self) -> None:
        self.designed: list[int] = []
        self.flown: list[tuple[str, int]] = []

    def design(self, cfg: TailorConfig, k: int, out: Path) -> ControllerFile:
        self.designed.append(k)
        layout = NetworkLayout(cfg.task)
        return ControllerFile(
            "coax", {cfg.task: NeuralNetwork(layout, np.full(layout.genome_size, float(k)))}, {}
        )

    def fly(self, controller: ControllerFile | None, instances: Any, j: int) -> dict[str, Any]:
        k = "pid" if controller is None else f"v{int(controller.networks['velocity'].genome[0])}"
        self.flown.append((k, j))
        assert len(instances) == 2 and instances.config.n_steps == 20
        # Own helicopter best: eq. 2 = 0.01 on the diagonal, 0.02 + 0.01 |k - j| off it.
        eq2 = (
            0.03
            if k == "pid"
            else 0.01 + (0.0 if k == f"v{j}" else 0.01 * (1 + abs(int(k[1:]) - j)))
        )
        return _cell([-eq2, -eq2])


def test_run_writes_the_table_and_resumes(tmp_path: Path) -> None:
    cfg = TailorConfig(
        (1, 2), generations=1, bootstrap=1, instances=1, eval_instances=2, eval_steps=20
    )
    s = _StandIns()
    r = run_tailor(cfg, tmp_path, design=s.design, fly=s.fly, progress=False)
    assert s.designed == [1, 2]
    assert sorted(s.flown) == sorted((k, j) for k in ("pid", "v1", "v2") for j in (1, 2))
    assert r["columns_own_best"] == 2 and r["diagonal_mean"] == pytest.approx(0.01)
    assert r["off_diagonal_mean"] == pytest.approx(0.03)
    for name in ("report.md", "report.json", "tailoring.png", "tailor.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "report.json").read_text())["columns"]["2"][
        "pid"
    ] == pytest.approx(0.03)
    md = (tmp_path / "report.md").read_text()
    assert "| v1 | **0.0100** | 0.0300 |" in md and "ultraswarm design tailor --variants 1,2" in md

    # A cut run: one cell lost. Resuming flies that cell only, and the table is the same.
    (tmp_path / "cells" / "v2_on_v1.json").unlink()
    s2 = _StandIns()
    r2 = run_tailor(cfg, tmp_path, design=s2.design, fly=s2.fly, progress=False)
    assert s2.flown == [("v2", 1)]
    assert r2 == r

    # Another configuration in the same directory is refused and changes nothing.
    before = (tmp_path / "report.json").read_text()
    with pytest.raises(ValueError, match="another tailoring run"):
        run_tailor(TailorConfig((1, 2, 3)), tmp_path, design=s2.design, fly=s2.fly, progress=False)
    assert (tmp_path / "report.json").read_text() == before
