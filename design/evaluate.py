"""The same task on "reality": a controller flies task instances on the JSBSim world in-process,
through the one simulation loop (World + InProcessLockstep + run_lockstep) and the autopilot's
in-process Vehicle, scored by design.tasks.Episode on SITL truth, as on the learned model.

Per instance: the vehicle starts on the floor below the instance's start at its reference
heading, a ground station arms it and takes off to the start height, lets it settle, streams
offboard setpoints (the episode's current waypoint, or the commanded velocity, with the reference
heading) and switches to OFFBOARD; the episode then runs N steps of the vehicle's control loop.
The controller is the baseline cascaded PID, or a controller file flown by
autopilot.control.neural.NeuralController (with the PID as its fallback for take-off: the
network flies only full position or velocity setpoints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from autopilot.control.neural import ControllerFile
from design.ground import InProcessGcs, RecordedVehicle
from design.tasks import Episode, TaskInstances
from flightcore.rotation import quat_to_euler

SETTLE_S = 2.0
STREAM_BEFORE_S = 0.5
SETPOINT_PERIOD_US = 50_000  # 20 Hz offboard stream, as MAVSDK sends


@dataclass
class InstanceResult:
    fitness: float
    visited: int
    crashed: bool
    lost: bool
    trace_pos_ned_m: np.ndarray = field(repr=False)
    trace_vel_ned_mps: np.ndarray = field(repr=False)
    trace_target: np.ndarray = field(repr=False)
    closest_m: list[float] = field(default_factory=list)  # per waypoint of the chain


def neural_core(controller: ControllerFile):
    """The flight code with the evolved networks as the controller (baseline as fallback)."""
    from autopilot.control import CascadedPid
    from autopilot.control.neural import NeuralController
    from autopilot.vehicle import default_core

    def make_controller(params):
        return NeuralController(controller, params, CascadedPid(params))

    return replace(default_core(), make_controller=make_controller)


def fly_instance(
    controller: ControllerFile | None,
    instances: TaskInstances,
    index: int,
    airframe: str = "coax",
    variant_seed: int = 1,
    seed: int = 0,
    log_dir: Path | None = None,
    vehicle_log_dir: Path | None = None,
) -> InstanceResult:
    """Fly instance `index` with the controller (None: the baseline PID). log_dir: the world's
    truth log; vehicle_log_dir: the vehicle's own flight log (to check the model on it)."""
    from autopilot.vehicle import Vehicle, VehicleConfig, default_core
    from design.collect import FLYING_VOLUME_M
    from sitl.launcher import vehicle_params
    from sitl.lockstep import InProcessLockstep
    from sitl.runner import run_lockstep
    from sitl.scenario import Scenario, VehicleSpec
    from sitl.world import World

    cfg = instances.config
    start = instances.start_ned_m[index]
    yaw_ref = float(instances.yaw_ref_rad[index])
    scenario = Scenario(
        name=f"design-eval-{cfg.task}",
        seed=seed,
        vehicles=(
            VehicleSpec(
                1,
                airframe=airframe,
                start_ned_m=(float(start[0]), float(start[1]), 0.0),
                yaw_deg=math.degrees(yaw_ref),
                variation_seed=variant_seed,
            ),
        ),
        arena_radius_m=FLYING_VOLUME_M[airframe][0],
        arena_height_m=FLYING_VOLUME_M[airframe][1],
    )
    world = World(scenario, log_dir)
    core = default_core() if controller is None else neural_core(controller)
    # Its airframe's mixer and gains, the fence of where it flies (the XCell: its field).
    config = VehicleConfig(sysid=1, params=vehicle_params(scenario, scenario.vehicles[0]))
    vehicle = RecordedVehicle(Vehicle(config, core=core), vehicle_log_dir)
    link = InProcessLockstep({1: vehicle})
    gcs = InProcessGcs(vehicle)
    one = TaskInstances(
        cfg,
        instances.start_ned_m[index : index + 1],
        instances.yaw_ref_rad[index : index + 1],
        None if instances.waypoints is None else instances.waypoints[index : index + 1],
        None if instances.commands is None else instances.commands[index : index + 1],
    )
    ep = Episode(one, 1)
    st: dict[str, int | None] = {"takeoff_sent": None, "takeoff_done": None, "offboard": None}
    trace: dict[str, list[np.ndarray]] = {"pos": [], "vel": [], "target": []}
    last_sp = [-(10**12)]

    def send_target(t_us: int, target: np.ndarray) -> None:
        if cfg.task == "waypoint":
            gcs.position_target(t_us, target, yaw_ref)
        else:
            gcs.velocity_target(t_us, target, yaw_ref)

    def on_frame(w: World) -> None:
        t_us = w.t_us
        gcs.poll(t_us)
        if not gcs.armed and st["takeoff_sent"] is None and t_us % 1_000_000 < w.frame_dt_us:
            gcs.arm()
        if gcs.armed and st["takeoff_sent"] is None:
            gcs.takeoff(-float(start[2]))
            st["takeoff_sent"] = t_us
        if st["takeoff_done"] is None and gcs.said("Takeoff complete") is not None:
            st["takeoff_done"] = t_us
        done_us = st["takeoff_done"]
        if done_us is None:
            return
        if st["offboard"] is None:
            # Stream the hold point, then switch: the episode starts once OFFBOARD is reported.
            if (
                t_us >= done_us + (SETTLE_S - STREAM_BEFORE_S) * 1e6
                and t_us - last_sp[0] >= SETPOINT_PERIOD_US
            ):
                hold = start if cfg.task == "waypoint" else np.zeros(3)
                send_target(t_us, hold)
                last_sp[0] = t_us
            if t_us >= done_us + SETTLE_S * 1e6:
                if gcs.in_offboard:
                    st["offboard"] = t_us
                elif (t_us - done_us) % 250_000 < w.frame_dt_us:
                    gcs.offboard_mode()
            return
        truth = w.truths()[1]
        euler = quat_to_euler(truth.q_ned_frd)
        ep.step(truth.pos_ned_m[None], truth.vel_ned_mps[None], euler[None])
        trace["pos"].append(np.array(truth.pos_ned_m))
        trace["vel"].append(np.array(truth.vel_ned_mps))
        target = ep.target()[0].copy()
        trace["target"].append(target)
        changed = len(trace["target"]) > 1 and not np.array_equal(trace["target"][-2], target)
        if changed or t_us - last_sp[0] >= SETPOINT_PERIOD_US:
            send_target(t_us, target)
            last_sp[0] = t_us

    def done(_w: World) -> bool:
        return ep.t >= cfg.n_steps

    budget_us = round((40.0 + cfg.n_steps * cfg.dt_s) * 1e6)
    try:
        result = run_lockstep(
            world, link, until_t_us=budget_us, should_stop=done, on_frame=on_frame
        )
    finally:
        vehicle.close()
        world.close()
    pos = np.array(trace["pos"]).reshape(-1, 3)
    closest: list[float] = []
    if cfg.task == "waypoint" and one.waypoints is not None and len(pos):
        closest = [float(np.min(np.linalg.norm(pos - wp, axis=1))) for wp in one.waypoints[0]]
    complete = ep.t >= cfg.n_steps
    return InstanceResult(
        fitness=float(ep.fitness()[0]) if complete else -math.inf,
        visited=int(ep.visited[0]) if cfg.task == "waypoint" else 0,
        crashed=bool(result.crashes),
        lost=bool(ep.lost[0]) or not complete,
        trace_pos_ned_m=pos,
        trace_vel_ned_mps=np.array(trace["vel"]).reshape(-1, 3),
        trace_target=np.array(trace["target"]).reshape(-1, 3),
        closest_m=closest,
    )


def evaluate_on_jsbsim(
    controller: ControllerFile | None,
    instances: TaskInstances,
    airframe: str = "coax",
    variant_seed: int = 1,
    seed: int = 0,
    map_fn=map,
    vehicle_log_root: Path | None = None,
) -> list[InstanceResult]:
    """Every instance, in order. map_fn: how to fan the runs out (builtins.map in-process,
    or the Ray backend's map); each run is independent and seeded, so the results do not
    depend on it. vehicle_log_root: keep each run's vehicle flight log in root/<index>/."""
    from functools import partial

    run = partial(
        _fly_one, controller=controller, instances=instances, airframe=airframe,
        variant_seed=variant_seed, seed=seed, vehicle_log_root=vehicle_log_root,
    )  # fmt: skip
    return list(map_fn(run, range(len(instances))))


def _fly_one(index: int, vehicle_log_root: Path | None = None, **kw) -> InstanceResult:
    logs = None if vehicle_log_root is None else Path(vehicle_log_root) / str(index)
    return fly_instance(index=index, vehicle_log_dir=logs, **kw)
