"""The shipped, pipeline-made coax controllers flown on JSBSim by the in-process autopilot,
judged on SITL truth: the waypoint controller (design/controllers/coax_waypoint.json; README.md
gives the commands that made it) through an eq. 1 waypoint chain it was never evolved on, and
the velocity controller (coax_velocity.json) through an unseen eq. 2 instance.

What it achieves (measured, docs/design.md): in the 10 s episode it visits the first two
waypoints of this chain within 0.305 m; the chain's later waypoints are out of the toy's reach
in 10 s (mean spacing 5.33 m at about 1 m/s). The bounds below are that measurement."""

from __future__ import annotations

from pathlib import Path

import pytest

import design
from autopilot.control.neural import parse_controller_file
from design.evaluate import fly_instance
from design.pipeline import EVAL_SEED_OFFSET, task_config
from design.tasks import VISIT_RADIUS_M, make_instances

pytestmark = pytest.mark.sitl

CONTROLLER = Path(design.__file__).parent / "controllers" / "coax_waypoint.json"


def test_the_shipped_coax_controller_flies_the_waypoint_chain() -> None:
    controller = parse_controller_file(CONTROLLER.read_text(), "coax")
    assert controller.provenance["designed_by"] == "ultraswarm design evolve"
    assert controller.provenance["model"]["provenance"]["variant_seed"] == 1
    # The evaluation instances of `ultraswarm design evaluate --seed 0` (unseen in evolution).
    instances = make_instances(task_config("waypoint", "coax"), EVAL_SEED_OFFSET, 4)
    flown = fly_instance(controller, instances, 0, airframe="coax", variant_seed=1, seed=0)
    assert not flown.crashed and not flown.lost  # the full episode, no crash
    assert flown.visited >= 2, flown.closest_m
    assert max(flown.closest_m[:2]) <= VISIT_RADIUS_M  # each within 1 ft, on truth
    assert flown.fitness > 0.4  # eq. 1, m/s (measured 0.445; the PID flies 0.60 here)


def test_the_shipped_coax_velocity_controller_flies_the_velocity_task() -> None:
    """design/controllers/coax_velocity.json (README.md gives the command) on eq. 2's instance 0
    of `design evaluate --task velocity --seed 0`, scaled to the coax: the full episode, no
    crash, eq. 2 as measured (0.0233 m^2/s^2; the PID flies 0.0191 here)."""
    path = CONTROLLER.with_name("coax_velocity.json")
    controller = parse_controller_file(path.read_text(), "coax")
    assert controller.provenance["evolution"]["task"]["speed_scale"] == 0.3
    instances = make_instances(task_config("velocity", "coax"), EVAL_SEED_OFFSET, 4)
    flown = fly_instance(controller, instances, 0, airframe="coax", variant_seed=1, seed=0)
    assert not flown.crashed and not flown.lost
    assert -flown.fitness < 0.03  # eq. 2, m^2/s^2
