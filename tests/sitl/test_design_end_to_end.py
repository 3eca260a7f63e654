"""A small design, end to end on SITL: an excitation flight of a coax variant through the one
simulation loop, identification from the vehicle's own flight log, a few generations of the
paper's ES on the learned model (fitness improves), and the evolved controller file flown on
JSBSim by the in-process autopilot without a crash."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from autopilot.control.neural import NetworkLayout, parse_controller_file
from design.collect import CollectConfig, collect
from design.evaluate import fly_instance
from design.evolve import INIT_SIGMA, Evolution, EvolutionConfig, model_evaluator
from design.fit import fit_logs
from design.learned_sim import evaluate_on_model
from design.pipeline import controller_file
from design.tasks import TaskConfig, make_instances

pytestmark = pytest.mark.sitl


def test_collect_fit_evolve_and_fly(tmp_path: Path) -> None:
    res = collect(
        tmp_path / "c", CollectConfig(variant_seed=3, seed=1, axis_window_s=3.0, joint_window_s=8.0)
    )
    assert res.ok, res.to_json()  # no crash, took off, stayed in the arena
    assert len(res.flight_logs) == 1
    fit = fit_logs(res.flight_logs, airframe="coax", variant=3, refine=False)
    assert fit.model.provenance["variant_seed"] == 3
    # The learned model predicts the held-out part better than the linear baseline at 1 s.
    assert fit.errors["acceleration"]["1"]["vel_mps"] < fit.errors["linear"]["1"]["vel_mps"]

    task = TaskConfig("waypoint", n_steps=300)
    cfg = EvolutionConfig(task, generations=8, bootstrap=2, instances=2, seed=2)
    layout = NetworkLayout("waypoint", cfg.hidden)
    st = Evolution(cfg, model_evaluator(fit.model, layout)).run()
    unseen = make_instances(task, 77, 4)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xE5]))
    first = rng.normal(0.0, INIT_SIGMA, (33, layout.genome_size))
    before = evaluate_on_model(fit.model, layout, first, unseen).max()
    after = evaluate_on_model(fit.model, layout, st.population[:1], unseen)[0]
    assert after > before, (before, after)

    path = tmp_path / "controller.json"
    path.write_text(controller_file(fit.model, cfg, st, {}).dumps())
    controller = parse_controller_file(path.read_text(), "coax")
    flown = fly_instance(controller, unseen, 0, airframe="coax", variant_seed=3, seed=1)
    # The world's crash detector saw no crash and the episode ran its N steps. (What it does not
    # show: a network of a few generations does not hold altitude on JSBSim; it sinks, and the
    # baseline takes over below 0.5 m, near the floor. That is the reality gap this test cannot
    # close; see docs/design.md.)
    assert not flown.crashed and not flown.lost
    assert len(flown.trace_pos_ned_m) == task.n_steps
