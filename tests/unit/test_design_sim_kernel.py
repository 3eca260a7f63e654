"""The compiled learned-model simulator (design.sim_kernel) against the numpy forms it compiles:
the network forward against apply_network and the observation against observe on random genomes
and states (1e-12), whole evaluations (fitness and traces) on both tasks, the bootstrap and the
robustness draws; the numpy form taken when numba is missing."""

from __future__ import annotations

import sys
from collections.abc import Iterator

import numpy as np
import pytest

from autopilot.control.neural import NetworkLayout, apply_network, network_weights, observe
from design import learned_sim
from design.learned_sim import compiled_status, evaluate_on_model, fly_on_model
from design.synthetic import coax_like_model
from design.tasks import TaskConfig, make_instances

pytestmark = [
    pytest.mark.unit,
    pytest.mark.skipif(not compiled_status()[0], reason=compiled_status()[1]),
]
TOL = 1e-12


@pytest.mark.parametrize("task", ["waypoint", "velocity"])
@pytest.mark.parametrize("hidden", [1, 3, 7])
def test_the_compiled_network_is_the_vehicles_network(task: str, hidden: int) -> None:
    from design import sim_kernel

    layout = NetworkLayout(task, hidden)
    rng = np.random.default_rng(hidden)
    genomes = rng.normal(0.0, 1.0, (9, layout.genome_size))
    obs = rng.normal(0.0, 2.0, (9, 5, 12))
    w = network_weights(layout, genomes)
    w1, b1, w2, b2 = (np.ascontiguousarray(a[:, 0]) for a in (w.w1, w.b1, w.w2, w.b2))
    ours = sim_kernel.network_batch(w1, b1, w2, b2, obs)
    np.testing.assert_allclose(ours, apply_network(w, obs), rtol=0, atol=TOL)


@pytest.mark.parametrize("task", ["waypoint", "velocity"])
def test_the_compiled_observation_is_observe(task: str) -> None:
    from design import sim_kernel
    from design.model import ModelState

    rng = np.random.default_rng(7)
    n = 50
    q = rng.normal(size=(n, 4))
    s = ModelState.hover(n)
    s.q_ned_frd = q / np.linalg.norm(q, axis=1, keepdims=True)
    s.__post_init__()
    euler, omega = s.euler_rad, rng.normal(size=(n, 3))
    vel, pos, target = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    yaw_ref = rng.uniform(-4.0, 4.0, n)
    expected = observe(task, euler, omega, vel, pos, target, yaw_ref, r_ned_frd=s.r_ned_frd)
    code = sim_kernel.WAYPOINT if task == "waypoint" else sim_kernel.VELOCITY
    for b in range(n):
        out = np.empty(12)
        sim_kernel.observe_one(code, euler[b], omega[b], vel[b], pos[b], target[b], yaw_ref[b],
                               np.ascontiguousarray(s.r_ned_frd[b]), out)  # fmt: skip
        np.testing.assert_allclose(out, expected[b], rtol=0, atol=TOL)


@pytest.mark.parametrize(
    ("task", "extra", "heading_only"),
    [
        ("waypoint", {}, False),
        ("waypoint", {}, True),
        ("velocity", {"speed_scale": 0.3}, False),
        ("waypoint", {"start_speed_mps": 0.4, "model_spread": 0.3}, False),
        ("velocity", {"speed_scale": 0.3, "start_speed_mps": 0.4, "model_spread": 0.3}, False),
    ],
)
def test_a_compiled_evaluation_is_the_numpy_evaluation(
    task: str, extra: dict[str, float], heading_only: bool
) -> None:
    """Fitness and traces agree to rounding over 150 steps, with half the genomes small (they
    hover on) and half large (most are lost on the way: the freezing and lost scoring run)."""
    model = coax_like_model()
    layout = NetworkLayout(task)
    inst = make_instances(TaskConfig(task, n_steps=150, **extra), 4, 3)  # type: ignore[arg-type]
    sigma = np.repeat([0.05, 3.0], 4)[:, None]
    genomes = np.random.default_rng(1).normal(0.0, 1.0, (8, layout.genome_size)) * sigma
    fc, tc = fly_on_model(model, layout, genomes, inst, heading_only, True, compiled=True)
    fn, tn = fly_on_model(model, layout, genomes, inst, heading_only, True, compiled=False)
    np.testing.assert_allclose(fc, fn, rtol=TOL, atol=TOL)
    assert tc.keys() == tn.keys() == {"pos_ned_m", "vel_ned_mps", "target"}
    for name in tc:
        np.testing.assert_allclose(tc[name], tn[name], rtol=1e-9, atol=1e-9, err_msg=name)
    assert fn[4:].max() < fn[:4].min()  # the large genomes fly worse


@pytest.fixture
def no_numba(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """This process as if numba were not installed: `import numba` fails, the kernel not loaded."""
    monkeypatch.setitem(sys.modules, "numba", None)  # a None entry makes the import raise
    monkeypatch.delitem(sys.modules, "design.sim_kernel", raising=False)
    learned_sim._kernel.cache_clear()
    yield
    learned_sim._kernel.cache_clear()


def test_without_numba_the_numpy_form_runs(no_numba: None) -> None:
    assert compiled_status() == (False, "numba not installed")
    model = coax_like_model()
    layout = NetworkLayout("waypoint")
    inst = make_instances(TaskConfig("waypoint", n_steps=50), 2, 2)
    genomes = np.random.default_rng(2).normal(0.0, 0.05, (3, layout.genome_size))
    fit = evaluate_on_model(model, layout, genomes, inst)
    np.testing.assert_array_equal(
        fit, evaluate_on_model(model, layout, genomes, inst, compiled=False)
    )
    with pytest.raises(RuntimeError, match="numba not installed"):
        evaluate_on_model(model, layout, genomes, inst, compiled=True)
