"""Evaluation backends: chunks of a population give bit-identical fitness to one batch, and a
real local Ray cluster runs the same evolution to the same result as this process."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.neural import NetworkLayout
from design.backend import LocalBackend, RayBackend
from design.evolve import Evolution, EvolutionConfig
from design.learned_sim import evaluate_on_model
from design.synthetic import coax_like_model
from design.tasks import TaskConfig, make_instances


@pytest.mark.unit
def test_chunks_of_a_population_score_bit_identically() -> None:
    model = coax_like_model()
    layout = NetworkLayout("waypoint")
    inst = make_instances(TaskConfig("waypoint", n_steps=120), 3, 3)
    genomes = np.random.default_rng(0).normal(0, 0.2, (33, layout.genome_size))
    whole = evaluate_on_model(model, layout, genomes, inst)
    parts = np.concatenate(
        [evaluate_on_model(model, layout, p, inst) for p in np.array_split(genomes, 4)]
    )
    assert np.array_equal(whole, parts)


@pytest.mark.scaleout
def test_ray_local_cluster_gives_the_same_evolution() -> None:
    pytest.importorskip("ray")
    model = coax_like_model()
    cfg = EvolutionConfig(
        TaskConfig("waypoint", n_steps=100), generations=3, bootstrap=1, instances=2, seed=5
    )
    layout = NetworkLayout("waypoint", cfg.hidden)
    local = Evolution(cfg, LocalBackend().model_evaluator(model, layout)).run()
    ray_backend = RayBackend("local", chunks=2)
    try:
        remote = Evolution(cfg, ray_backend.model_evaluator(model, layout)).run()
        squares = ray_backend.map(lambda x: x * x, range(5))
    finally:
        ray_backend.shutdown()
    assert np.array_equal(local.population, remote.population)
    assert local.best_fitness == remote.best_fitness
    assert squares == [0, 1, 4, 9, 16]
