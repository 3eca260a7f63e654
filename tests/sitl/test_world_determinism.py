"""The world is a pure function of its scenario and seed: two runs give bit-identical truth."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autopilot.hal import ActuatorFrame
from sitl.airframe import hover_trim
from sitl.scenario import load_scenario
from sitl.truth_log import read_truth_log
from sitl.world import World

pytestmark = pytest.mark.sitl


def _fly_open_loop(log_dir: Path, seed: int, frames: int = 200) -> bytes:
    scenario = replace(load_scenario("three"), seed=seed)
    world = World(scenario, log_dir)
    trim = hover_trim("coax")
    sensed = []
    for k in range(frames):
        # Motors spun up over the first second, then a small cyclic input: every model moves.
        ramp = min(1.0, k / 100)
        act = ActuatorFrame(
            world.t_us,
            trim["motor_upper"] * ramp * 1.02,
            trim["motor_lower"] * ramp * 1.02,
            0.05,
            -0.05,
            armed=True,
        )
        world.relay_packets()
        frames_now = world.sense()
        sensed.append(np.concatenate([frames_now[i].gyro_frd_radps for i in sorted(frames_now)]))
        world.advance(dict.fromkeys(world.vehicles, act))
    world.close()
    return np.asarray(sensed).tobytes() + (log_dir / "truth.bin").read_bytes()


def test_two_runs_with_one_seed_are_bit_identical(tmp_path: Path) -> None:
    a = _fly_open_loop(tmp_path / "a", seed=5)
    b = _fly_open_loop(tmp_path / "b", seed=5)
    assert a == b


def test_another_seed_differs_and_vehicles_differ(tmp_path: Path) -> None:
    assert _fly_open_loop(tmp_path / "a", seed=5) != _fly_open_loop(tmp_path / "c", seed=6)
    _, runs = read_truth_log(tmp_path / "a")
    # Per-airframe variation: the same commands fly three helicopters differently.
    climbs = [float(-runs[i]["d"][-1]) for i in (1, 2, 3)]
    assert len({round(c, 4) for c in climbs}) == 3
    assert all(c > 0.05 for c in climbs)
