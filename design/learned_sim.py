"""The learned model as a batched simulator: a population of P genomes times K task instances
flown at once, one array program per step (no Python loop over individuals or instances).

    fitness = evaluate_on_model(model, layout, genomes, instances)   # (P,), mean over K

Flight b = p*K + k flies genome p on instance k, starting in hover trim at the instance's start
and heading; every step: observation -> network (autopilot.control.neural.forward, the code the
vehicle runs) -> demands -> AccelModel.step -> Episode.step (design.tasks, eq. 1 / eq. 2).

Two forms of that program: the numpy form here (one array operation over the batch per stage per
step) and its compiled form (design.sim_kernel: the whole evaluation in one numba call, which
removes the call overhead of ~80 small numpy operations a step). The compiled form runs where
numba can (`compiled_status()` says), else the numpy form; both give the same numbers to
rounding (tests/unit/test_design_sim_kernel.py).
"""

from __future__ import annotations

import functools
from types import ModuleType

import numpy as np

from autopilot.control.neural import NetworkLayout, apply_network, network_weights, observe
from design.model import AccelModel, ModelState
from design.tasks import Episode, TaskInstances
from flightcore.constants import STANDARD_GRAVITY_MPS2


@functools.cache
def _kernel() -> tuple[ModuleType | None, str]:
    try:
        import numba

        from design import sim_kernel
    except ImportError:
        return None, "numba not installed"
    except Exception as exc:  # a numba/numpy mismatch, no cache dir: run numpy, say why
        return None, f"numba failed: {type(exc).__name__}: {exc}"
    return sim_kernel, f"numba {numba.__version__}"


def compiled_status() -> tuple[bool, str]:
    """Whether the compiled simulator runs here, and the compiler or why not."""
    kernel, detail = _kernel()
    return kernel is not None, detail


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
    compiled: bool | None = None,
) -> np.ndarray:
    """Fitness (P,) of each genome, the mean over the instances (to maximise)."""
    return fly_on_model(model, layout, genomes, instances, heading_only, compiled=compiled)[0]


def fly_on_model(
    model: AccelModel,
    layout: NetworkLayout,
    genomes: np.ndarray,
    instances: TaskInstances,
    heading_only: bool = False,
    record: bool = False,
    compiled: bool | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Fitness (P,) as evaluate_on_model, and with record the flown trajectories
    {"pos_ned_m": (N, P*K, 3), "vel_ned_mps": ..., "target": ...} for plots.
    compiled: None runs the compiled form where it can, True insists on it, False runs numpy."""
    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    pop, k = genomes.shape[0], len(instances)
    cfg = instances.config
    if layout.task != cfg.task:
        raise ValueError(f"network for the {layout.task} task cannot fly the {cfg.task} task")
    kernel, detail = _kernel() if compiled is not False else (None, "")
    if compiled and kernel is None:
        raise RuntimeError(f"the compiled simulator cannot run here: {detail}")
    s = initial_states(model, instances, pop)
    if kernel is not None:
        return _fly_compiled(kernel, model, layout, genomes, instances, s, heading_only, record)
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


def _fly_compiled(
    kernel: ModuleType,
    model: AccelModel,
    layout: NetworkLayout,
    genomes: np.ndarray,
    instances: TaskInstances,
    s: ModelState,
    heading_only: bool,
    record: bool,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """fly_on_model's loop as one call of design.sim_kernel.fly."""
    cfg = instances.config
    pop, k = genomes.shape[0], len(instances)
    w = network_weights(layout, genomes)
    if instances.coeff_scale is None:
        matrices = model.batch_matrix(np.ones((1, len(model.coeffs))))
    else:
        matrices = model.batch_matrix(np.tile(instances.coeff_scale, (pop, 1)))
    empty = np.zeros((k, 1, 3))
    n_trace = cfg.n_steps if record else 0
    traces = [np.zeros((n_trace, pop * k, 3)) for _ in range(3)]
    waypoint = cfg.task == "waypoint"
    ep = Episode(instances, pop * k, heading_only)  # its per-flight heading and lost score
    # In the order of sim_kernel.fly's arguments; the kernel writes its own copies.
    state = (s.pos_ned_m, s.vel_frd_mps, s.q_ned_frd, s.r_ned_frd, s.omega_frd_radps, s.lag, s.bar)
    totals = kernel.fly(
        kernel.WAYPOINT if waypoint else kernel.VELOCITY,
        heading_only,
        cfg.n_steps,
        cfg.dt_s,
        k,
        *(np.ascontiguousarray(a[:, 0]) for a in (w.w1, w.b1, w.w2, w.b2)),
        matrices,
        model._lag_gains(cfg.dt_s),
        1.0 - cfg.dt_s / model.taus_s[3],
        *state,
        ep.yaw_ref,
        instances.start_ned_m,
        instances.waypoints if waypoint else empty,
        empty if waypoint else instances.commands,
        ep.lost_value,
        record,
        *traces,
    )
    fit = (totals / max(cfg.n_steps, 1)).reshape(pop, k).mean(axis=1)
    names = ("pos_ned_m", "vel_ned_mps", "target")
    return fit, dict(zip(names, traces, strict=True)) if record else {}


def _freeze(s: ModelState, lost: np.ndarray) -> None:
    for a in (s.vel_frd_mps, s.omega_frd_radps, s.lag, s.bar):
        a[lost] = 0.0
    s.pos_ned_m[lost] = np.nan_to_num(s.pos_ned_m[lost])
    s.q_ned_frd[lost] = np.array([1.0, 0.0, 0.0, 0.0])
    s.r_ned_frd[lost] = np.eye(3)
