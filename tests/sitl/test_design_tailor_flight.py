"""The tailoring table on the real pieces, small: two controllers evolved for a couple of
generations (design.pipeline.evolve_step, on a CoaX-like model nudged per variant, standing in for
the excitation flight and fit, which tests/sitl/test_design_end_to_end.py flies) and every
controller plus the PID flown on two coax variants on JSBSim in-process, a short episode each."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.control.neural import ControllerFile, parse_controller_file
from design.model import AccelModel
from design.pipeline import evolve_step
from design.synthetic import coax_like_model
from design.tailor import TailorConfig, run_tailor

pytestmark = pytest.mark.sitl


def _design(cfg: TailorConfig, k: int, out: Path) -> ControllerFile:
    base = coax_like_model()
    model = AccelModel(base.coeffs * (1.0 + 0.05 * (k - 1)), base.taus_s)
    evolve_step(model, cfg.evolve_args(), out / "evolve")
    return parse_controller_file((out / "evolve" / "controller.json").read_text(), "coax")


def test_two_variants_on_jsbsim(tmp_path: Path) -> None:
    cfg = TailorConfig(
        (1, 2), generations=2, bootstrap=1, instances=1, eval_instances=1, eval_steps=30
    )
    r = run_tailor(cfg, tmp_path, design=_design, progress=False)
    assert sorted(p.name for p in (tmp_path / "cells").iterdir()) == [
        f"{row}_on_v{j}.json" for row in ("pid", "v1", "v2") for j in (1, 2)
    ]
    for row in ("pid", "v1", "v2"):
        for j in ("1", "2"):
            cell = r["table"][row][j]
            # Every flight ran its 30 steps without a crash and scored a finite eq. 2.
            assert cell["crashes"] == 0 and cell["incomplete"] == 0, (row, j, cell)
            assert math.isfinite(cell["score"]) and cell["score"] >= 0.0
    own = [r["columns"][j]["own"] for j in ("1", "2")]
    assert np.isclose(r["diagonal_mean"], np.mean(own))
    assert (tmp_path / "report.md").read_text().count("| v") >= 4
    assert "evaluations" in r["designs"]["1"]  # the evolve step's own record was read
