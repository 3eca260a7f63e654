"""The learned model as a batched simulator: a population of P genomes times K task instances
flown at once, one array program per step (no Python loop over individuals or instances).

    fitness = evaluate_on_model(model, layout, genomes, instances)   # (P,), mean over K

Flight b = p*K + k flies genome p on instance k, starting in hover trim at the instance's start
and heading; every step: observation -> network (autopilot.control.neural.forward, the code the
vehicle runs) -> demands -> AccelModel.step -> Episode.step (design.tasks, eq. 1 / eq. 2).
"""

from __future__ import annotations

import numpy as np

from autopilot.control.neural import NetworkLayout, apply_network, network_weights, observe
from design.model import AccelModel, ModelState
from design.tasks import Episode, TaskInstances
from flightcore.constants import STANDARD_GRAVITY_MPS2


def hover_demand(model: AccelModel) -> np.ndarray:
    """The demand (DEMAND_NAMES order) that holds the model in level hover: the collective
    cancels gravity and the cyclic/yaw cancel the rate offsets."""
    c = model.coefficient
    coll = (-STANDARD_GRAVITY_MPS2 - c("w:1")) / c("w:d_coll") if c("w:d_coll") else 0.0
    roll = -c("p:1") / c("p:d_roll") if c("p:d_roll") else 0.0
    pitch = -c("q:1") / c("q:d_pitch") if c("q:d_pitch") else 0.0
    yaw = -(c("r:1") + c("r:d_coll") * coll) / c("r:d_yaw") if c("r:d_yaw") else 0.0
    return np.array([1.0 + coll, yaw, roll, pitch])


def initial_states(model: AccelModel, instances: TaskInstances, population: int) -> ModelState:
    k = len(instances)
    s = ModelState.hover(
        population * k,
        np.tile(instances.start_ned_m, (population, 1)),
        np.tile(instances.yaw_ref_rad, population),
    )
    if instances.coeff_scale is None:
        trim = np.tile(hover_demand(model), (k, 1))
    else:  # each instance's own helicopter in its own trim (setup, once per evaluation)
        trim = np.array(
            [
                hover_demand(model.with_params(model.coeffs * c, model.taus_s))
                for c in instances.coeff_scale
            ]
        )
    s.lag[:] = np.tile(trim, (population, 1)) - np.array([1.0, 0.0, 0.0, 0.0])
    if instances.start_vel_ned_mps is not None:
        # Level at the start heading, so NED -> body is the heading's rotation.
        s.vel_frd_mps = np.einsum(
            "bji,bj->bi", s.r_ned_frd, np.tile(instances.start_vel_ned_mps, (population, 1))
        )
    return s


def evaluate_on_model(
    model: AccelModel,
    layout: NetworkLayout,
    genomes: np.ndarray,
    instances: TaskInstances,
    heading_only: bool = False,
) -> np.ndarray:
    """Fitness (P,) of each genome, the mean over the instances (to maximise)."""
    return fly_on_model(model, layout, genomes, instances, heading_only)[0]


def fly_on_model(
    model: AccelModel,
    layout: NetworkLayout,
    genomes: np.ndarray,
    instances: TaskInstances,
    heading_only: bool = False,
    record: bool = False,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Fitness (P,) as evaluate_on_model, and with record the flown trajectories
    {"pos_ned_m": (N, P*K, 3), "vel_ned_mps": ..., "target": ...} for plots."""
    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    pop, k = genomes.shape[0], len(instances)
    cfg = instances.config
    if layout.task != cfg.task:
        raise ValueError(f"network for the {layout.task} task cannot fly the {cfg.task} task")
    s = initial_states(model, instances, pop)
    ep = Episode(instances, pop * k, heading_only=heading_only)
    yaw_ref = ep.yaw_ref.reshape(pop, k)
    trace: dict[str, list[np.ndarray]] = {"pos_ned_m": [], "vel_ned_mps": [], "target": []}
    weights = network_weights(layout, genomes)
    matrix = None
    if instances.coeff_scale is not None:
        matrix = model.batch_matrix(np.tile(instances.coeff_scale, (pop, 1)))
    euler = s.euler_rad
    vel_ned = s.vel_ned_mps
    for _ in range(cfg.n_steps):
        obs = observe(
            cfg.task,
            euler.reshape(pop, k, 3),
            s.omega_frd_radps.reshape(pop, k, 3),
            vel_ned.reshape(pop, k, 3),
            s.pos_ned_m.reshape(pop, k, 3),
            ep.target().reshape(pop, k, 3),
            yaw_ref,
            r_ned_frd=s.r_ned_frd.reshape(pop, k, 3, 3),
        )
        demand = apply_network(weights, obs).reshape(pop * k, 4)
        with np.errstate(all="ignore"):  # a diverging individual is scored as lost, not raised
            model.step(s, demand, cfg.dt_s, matrix)
            euler = s.euler_rad
            vel_ned = s.vel_ned_mps
        ep.step(s.pos_ned_m, vel_ned, euler)
        if record:
            trace["target"].append(ep.target().copy())
            trace["pos_ned_m"].append(s.pos_ned_m.copy())
            trace["vel_ned_mps"].append(vel_ned.copy())
        # Lost flights keep flying (masked in the score) but are kept finite.
        if ep.lost.any():
            _freeze(s, ep.lost)
    fit = ep.fitness().reshape(pop, k).mean(axis=1)
    return fit, {name: np.array(v) for name, v in trace.items() if v}


def _freeze(s: ModelState, lost: np.ndarray) -> None:
    for a in (s.vel_frd_mps, s.omega_frd_radps, s.lag, s.bar):
        a[lost] = 0.0
    s.pos_ned_m[lost] = np.nan_to_num(s.pos_ned_m[lost])
    s.q_ned_frd[lost] = np.array([1.0, 0.0, 0.0, 0.0])
    s.r_ned_frd[lost] = np.eye(3)
