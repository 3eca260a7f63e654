"""The paper's ES bookkeeping, determinism and resume; CMA-ES beside it; eq. 1 and eq. 2 on
hand-computed trajectories; the batched simulator against one individual at a time."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autopilot.control.neural import NetworkLayout
from design.evolve import (
    ELITE,
    POPULATION,
    SIGMA,
    Evolution,
    EvolutionConfig,
    es_next_population,
    load_checkpoint,
    model_evaluator,
)
from design.learned_sim import evaluate_on_model, fly_on_model
from design.model import COEFF_NAMES
from design.synthetic import coax_like_model
from design.tasks import (
    D_W_M,
    K_ALT_PER_S,
    K_HEADING_MPS_PER_RAD,
    Episode,
    TaskConfig,
    TaskInstances,
    make_instances,
)

pytestmark = pytest.mark.unit


def test_es_keeps_the_ten_best_and_fills_23_with_mutated_elite_copies() -> None:
    rng = np.random.default_rng(0)
    pop = rng.normal(size=(POPULATION, 50))
    fitness = rng.permutation(POPULATION).astype(float)
    nxt = es_next_population(pop, fitness, np.random.default_rng(1), np.ones(50))
    assert nxt.shape == (33, 50) and ELITE == 10 and POPULATION - ELITE == 23
    order = np.argsort(-fitness)
    np.testing.assert_array_equal(nxt[:10], pop[order[:10]])  # elite unchanged, best first
    parents = pop[order[:10]][np.arange(23) % 10]
    noise = nxt[10:] - parents
    # Each child is exactly one elite parent plus its own N(0, 0.01) noise: no recombination.
    assert abs(noise.std() - SIGMA) < 0.001 and abs(noise.mean()) < 0.001
    for child in nxt[10:]:
        dist = np.abs(pop[order[:10]] - child).max(axis=1)
        assert np.sum(dist < 6 * SIGMA) == 1
    # A mask freezes weights (the yaw bootstrap mutates the yaw module only).
    mask = np.zeros(50)
    mask[:5] = 1.0
    frozen = es_next_population(pop, fitness, np.random.default_rng(1), mask)
    np.testing.assert_array_equal(frozen[10:, 5:], parents[:, 5:])


def _config(method: str, **kw) -> EvolutionConfig:
    task = TaskConfig("waypoint", n_steps=200)
    return EvolutionConfig(task, method=method, generations=4, bootstrap=2, instances=2, **kw)


@pytest.mark.parametrize("method", ["es", "cma"])
def test_same_seed_same_result_and_resume_is_bit_identical(method: str, tmp_path: Path) -> None:
    model = coax_like_model()
    cfg = _config(method, seed=3)
    evaluate = model_evaluator(model, NetworkLayout("waypoint", cfg.hidden))
    whole = Evolution(cfg, evaluate).run()
    again = Evolution(cfg, evaluate).run()
    np.testing.assert_array_equal(whole.population, again.population)
    assert whole.best_fitness == again.best_fitness and whole.evaluations[-1] == 6 * 33
    # Stop after 3 generations, resume from the checkpoint, land on the same population.
    ckpt = tmp_path / "ckpt.npz"
    first = Evolution(cfg, evaluate, checkpoint=ckpt)

    class Stop(Exception):
        pass

    def stop_at_3(g: int) -> None:
        if g == 2:
            raise Stop

    with pytest.raises(Stop):
        first.run(on_generation=stop_at_3)
    resumed = Evolution(cfg, evaluate, checkpoint=ckpt, state=load_checkpoint(ckpt, cfg))
    assert resumed.state.generation == 3
    final = resumed.run()
    np.testing.assert_array_equal(final.population, whole.population)
    assert final.best_fitness == whole.best_fitness
    other = Evolution(_config(method, seed=4), evaluate).run()
    assert other.best_fitness != whole.best_fitness
    with pytest.raises(ValueError, match="another run"):
        load_checkpoint(ckpt, _config(method, seed=4))


def test_a_short_evolution_improves_the_task_fitness() -> None:
    model = coax_like_model()
    cfg = EvolutionConfig(
        TaskConfig("waypoint", n_steps=300), generations=25, bootstrap=5, instances=3, seed=1
    )
    layout = NetworkLayout("waypoint", cfg.hidden)
    st = Evolution(cfg, model_evaluator(model, layout)).run()
    # Judged on instances evolution never saw: the champion beats the initial population's best.
    unseen = make_instances(cfg.task, 999, 6)
    first = np.random.default_rng(np.random.SeedSequence([1, 0xE5])).normal(
        0, 0.05, (33, layout.genome_size)
    )
    before = evaluate_on_model(model, layout, first, unseen).max()
    after = evaluate_on_model(model, layout, st.population[:1], unseen)[0]
    assert after > before + 0.05, (before, after)


def _scripted(inst: TaskInstances, pos: np.ndarray, vel: np.ndarray, euler: np.ndarray) -> float:
    ep = Episode(inst, 1)
    for k in range(len(pos)):
        ep.step(pos[k : k + 1], vel[k : k + 1], euler[k : k + 1])
    return float(ep.fitness()[0])


def test_eq1_on_hand_computed_trajectories() -> None:
    dt, n = 0.01, 100
    cfg = TaskConfig("waypoint", n_steps=n, dt_s=dt, waypoints=1)
    start, wp = np.array([0.0, 0.0, -1.5]), np.array([10.0, 0.0, -1.5])
    inst = TaskInstances(cfg, start[None], np.zeros(1), waypoints=wp[None, None])
    t = np.arange(1, n + 1) * dt
    level = np.zeros((n, 3))
    # Straight along the path at 1 m/s, level, on heading: eq. 1 = the progress rate, 1 m/s.
    on_path = start + np.outer(t, [1.0, 0.0, 0.0])
    assert _scripted(inst, on_path, np.tile([1.0, 0, 0], (n, 1)), level) == pytest.approx(1.0)
    # 0.5 m high and to the side, D_W from the line in all (w_h = 1/2): 0.5 * 1 - K_ALT * 0.5.
    off = on_path + np.array([0.0, math.sqrt(D_W_M**2 - 0.25), -0.5])
    off[0] = start + np.array([0.01, 0.0, 0.0])  # first step: along only
    expected = (0.5 * 1.0 * (n - 1) + 1.0 - K_ALT_PER_S * 0.5 * (n - 1)) / n
    assert _scripted(inst, off, np.zeros((n, 3)), level) == pytest.approx(expected)
    # Hovering at the start 0.2 rad off the reference heading: only the heading penalty.
    still = np.tile(start, (n, 1))
    yawed = np.tile([0.0, 0.0, 0.2], (n, 1))
    assert _scripted(inst, still, np.zeros((n, 3)), yawed) == pytest.approx(
        -K_HEADING_MPS_PER_RAD * 0.2
    )


def test_eq1_visits_a_waypoint_within_a_foot_and_goes_on_from_it() -> None:
    dt, n = 0.1, 20
    cfg = TaskConfig("waypoint", n_steps=n, dt_s=dt, waypoints=2)
    start = np.array([0.0, 0.0, -1.5])
    wps = np.array([[1.0, 0.0, -1.5], [1.0, 1.0, -1.5]])
    inst = TaskInstances(cfg, start[None], np.zeros(1), waypoints=wps[None])
    ep = Episode(inst, 1)
    ep.step(np.array([[0.72, 0.0, -1.5]]), np.zeros((1, 3)), np.zeros((1, 3)))  # 0.28 m short
    assert ep.visited[0] == 1 and np.allclose(ep.target(), wps[1])
    ep.step(np.array([[0.72, 0.5, -1.5]]), np.zeros((1, 3)), np.zeros((1, 3)))
    # Second step: 0.5 m along the new segment, 0.28 m off it.
    w = 1.0 / (1.0 + (0.28 / D_W_M) ** 3)
    assert ep.total[0] == pytest.approx(0.72 / dt + w * 0.5 / dt)


def test_eq2_on_a_hand_computed_trajectory() -> None:
    n = 50
    cfg = TaskConfig("velocity", n_steps=n)
    cmds = np.zeros((1, n, 3))
    cmds[0, 25:] = [0.3, 0.0, -0.1]
    inst = TaskInstances(cfg, np.zeros((1, 3)), np.zeros(1), commands=cmds)
    vel = np.zeros((n, 3))
    vel[25:] = [0.2, 0.1, -0.1]  # 0.1 short and 0.1 sideways: |e|^2 = 0.02 for half the steps
    fit = _scripted(inst, np.zeros((n, 3)), vel, np.zeros((n, 3)))
    assert -fit == pytest.approx(0.5 * 0.02)


def test_velocity_instances_follow_the_paper_schedule() -> None:
    inst = make_instances(TaskConfig("velocity", speed_scale=1.0), seed=5, k=8)
    assert inst.commands is not None
    for cmds, yaw in zip(inst.commands, inst.yaw_ref_rad, strict=True):
        assert np.all(cmds[:12] == 0.0)  # from hover
        changes = np.flatnonzero(np.any(np.diff(cmds, axis=0) != 0, axis=1)) + 1
        holds = np.diff(np.concatenate([[0], changes]))
        assert np.all((holds >= 12) & (holds <= 350))
        assert np.linalg.norm(cmds, axis=1).max() <= 3.05 + 1e-9
        c, s = math.cos(yaw), math.sin(yaw)
        body = cmds @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # back to heading axes
        steps = np.abs(np.diff(body, axis=0)).max()
        assert steps <= 2 * 1.07 + 1e-9
    again = make_instances(TaskConfig("velocity"), seed=5, k=8)
    np.testing.assert_array_equal(inst.commands, again.commands)


def test_the_batched_simulator_equals_one_individual_at_a_time() -> None:
    model = coax_like_model()
    layout = NetworkLayout("velocity")
    cfg = TaskConfig("velocity", n_steps=150, speed_scale=0.3)
    inst = make_instances(cfg, 2, 3)
    genomes = np.random.default_rng(4).normal(0, 0.3, (5, layout.genome_size))
    batched = evaluate_on_model(model, layout, genomes, inst)
    single = [evaluate_on_model(model, layout, g[None], inst)[0] for g in genomes]
    np.testing.assert_allclose(batched, single, rtol=1e-12)


def test_robustness_draws_are_seeded_and_leave_the_task_alone() -> None:
    plain = make_instances(TaskConfig("waypoint"), seed=3, k=4)
    cfg = TaskConfig("waypoint", start_speed_mps=0.5, model_spread=0.2)
    robust = make_instances(cfg, seed=3, k=4)
    again = make_instances(cfg, seed=3, k=4)
    assert plain.start_vel_ned_mps is None and plain.coeff_scale is None
    assert robust.waypoints is not None and plain.waypoints is not None
    np.testing.assert_array_equal(robust.waypoints, plain.waypoints)  # same chains
    assert robust.start_vel_ned_mps is not None and robust.coeff_scale is not None
    np.testing.assert_array_equal(robust.coeff_scale, again.coeff_scale)
    assert np.abs(robust.start_vel_ned_mps).max() <= 0.5
    assert np.abs(robust.coeff_scale - 1.0).max() <= 0.2 and robust.coeff_scale.std() > 0.05
    constant = [i for i, n in enumerate(COEFF_NAMES) if n.endswith(":1")]
    np.testing.assert_array_equal(robust.coeff_scale[:, constant], 1.0)  # trim stays put
    with pytest.raises(ValueError, match="model_spread"):
        TaskConfig("waypoint", model_spread=1.5)


def test_a_perturbed_flight_is_the_flight_of_the_perturbed_model() -> None:
    """Per-instance coefficient scales fly each instance on its own helicopter: the batch equals
    flying the model with those coefficients, instance by instance."""
    model = coax_like_model()
    layout = NetworkLayout("waypoint")
    cfg = TaskConfig("waypoint", n_steps=120, start_speed_mps=0.4, model_spread=0.3)
    inst = make_instances(cfg, 6, 3)
    genomes = np.random.default_rng(5).normal(0, 0.3, (4, layout.genome_size))
    batched = fly_on_model(model, layout, genomes, inst)[0]
    assert inst.coeff_scale is not None and inst.start_vel_ned_mps is not None
    per_instance = []
    for k in range(3):
        own = model.with_params(model.coeffs * inst.coeff_scale[k], model.taus_s)
        one = replace(
            inst,
            start_ned_m=inst.start_ned_m[k : k + 1],
            yaw_ref_rad=inst.yaw_ref_rad[k : k + 1],
            waypoints=None if inst.waypoints is None else inst.waypoints[k : k + 1],
            start_vel_ned_mps=inst.start_vel_ned_mps[k : k + 1],
            coeff_scale=None,
        )
        per_instance.append(fly_on_model(own, layout, genomes, one)[0])
    np.testing.assert_allclose(batched, np.mean(per_instance, axis=0), rtol=1e-9, atol=1e-12)
    # And the perturbations matter: the nominal model scores otherwise.
    nominal = replace(inst, coeff_scale=None, start_vel_ned_mps=None)
    assert not np.allclose(fly_on_model(model, layout, genomes, nominal)[0], batched)
