"""Data collection (`ultraswarm design collect`): an excitation flight of one SITL helicopter of
a given airframe and variant seed.

The one simulation loop (sitl.world.World + sitl.lockstep.InProcessLockstep +
sitl.runner.run_lockstep) flies the autopilot's in-process Vehicle. Its VehicleCore is the flight
code with one change: between the baseline controller and the mixer sits the excitation
(design.excitation.ExcitingController, a stage on the controller seam). A ground station speaks
MAVLink to the vehicle as any would:
heartbeats, arm, take off to the hover height; once the vehicle reports "Takeoff complete" the
excitation plan starts, with the baseline holding the position throughout.

What identification uses is the vehicle's own flight log (estimate, IMU, actuators; the demands
are recovered from the actuators by design.mixer_inverse). SITL's truth log is written beside it
only to score the model. The run reports whether the flight stayed in the arena and crash-free.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from design.excitation import DEFAULT_AMPLITUDE, ExcitationPlan, ExcitingController
from design.ground import InProcessGcs, RecordedVehicle

SETTLE_S = 3.0  # hover after "Takeoff complete" before the excitation starts
# Where each airframe flies (radius, height, m): the 12 m arena; the XCell-60's outdoor field
# (as sitl/scenarios/xcell_*.toml).
FLYING_VOLUME_M = {"coax": (6.0, 6.0), "xcell": (50.0, 30.0)}
# Excitation per airframe (design.excitation): the XCell's cyclic moves a stiff rotor head
# (~57 rad/s^2 of roll per unit against the toy's bar-damped cyclic), so a smaller share.
AMPLITUDE = {"coax": DEFAULT_AMPLITUDE, "xcell": (0.1, 0.1, 0.15, 0.15)}


@dataclass(frozen=True)
class CollectConfig:
    airframe: str = "coax"
    variant_seed: int = 1  # which individual helicopter (sitl.variation)
    seed: int = 0  # the world's noise and the excitation's phases
    hover_alt_m: float = 1.5
    axis_window_s: float = 12.0
    joint_window_s: float = 30.0
    sensor_preset: str = "mpu6000"


@dataclass
class CollectResult:
    flight_logs: list[Path]
    truth_dir: Path
    sim_s: float
    wall_s: float
    takeoff_s: float | None
    excitation: dict[str, object]
    max_radius_m: float
    field_radius_m: float  # the flying volume's
    min_alt_m: float
    max_alt_m: float
    crashes: list[dict[str, object]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        inside = self.max_radius_m < self.field_radius_m
        return not self.crashes and self.takeoff_s is not None and inside

    def to_json(self) -> dict[str, object]:
        d = asdict(self)
        d["flight_logs"] = [str(p) for p in self.flight_logs]
        d["truth_dir"] = str(self.truth_dir)
        d["ok"] = self.ok
        return d


class _Exciter:
    """Holds the excitation stage the controller factory made, so the ground-station side can
    start the plan at take-off."""

    stage: ExcitingController | None = None


def _exciting_core(plan: ExcitationPlan, holder: _Exciter):
    from autopilot.control import CascadedPid
    from autopilot.vehicle import default_core

    core = default_core()

    def make_controller(params):
        # controller -> excitation -> the vehicle's mixer (the seam's demand stage)
        holder.stage = ExcitingController(CascadedPid(params), plan)
        return holder.stage

    return replace(core, make_controller=make_controller)


def collect(out_dir: Path, cfg: CollectConfig, progress: bool = False) -> CollectResult:
    """Fly one excitation flight; logs under out_dir/logs, truth under out_dir/truth."""
    from autopilot.vehicle import Vehicle, VehicleConfig
    from sitl.launcher import vehicle_params
    from sitl.lockstep import InProcessLockstep
    from sitl.runner import run_lockstep
    from sitl.scenario import Scenario, VehicleSpec
    from sitl.truth_log import read_truth_log
    from sitl.world import World

    out_dir = Path(out_dir)
    log_dir, truth_dir = out_dir / "logs", out_dir / "truth"
    log_dir.mkdir(parents=True, exist_ok=True)
    radius_m, height_m = FLYING_VOLUME_M[cfg.airframe]
    scenario = Scenario(
        name=f"design-collect-{cfg.airframe}-v{cfg.variant_seed}",
        seed=cfg.seed,
        sensor_preset=cfg.sensor_preset,
        vehicles=(VehicleSpec(1, airframe=cfg.airframe, variation_seed=cfg.variant_seed),),
        arena_radius_m=radius_m,
        arena_height_m=height_m,
    )
    plan = ExcitationPlan(
        start_s=SETTLE_S,
        axis_window_s=cfg.axis_window_s,
        joint_window_s=cfg.joint_window_s,
        amplitude=AMPLITUDE[cfg.airframe],
        seed=cfg.seed,
    )
    holder = _Exciter()
    world = World(scenario, truth_dir)
    vehicle = RecordedVehicle(
        Vehicle(
            VehicleConfig(sysid=1, params=vehicle_params(scenario, scenario.vehicles[0])),
            core=_exciting_core(plan, holder),
        ),
        log_dir,
    )
    link = InProcessLockstep({1: vehicle})
    gcs = InProcessGcs(vehicle)
    takeoff: dict[str, int | None] = {"sent": None, "done": None}
    budget_s = 60.0 + plan.end_s  # alignment, take-off and the plan, with room to spare
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(budget_s), desc="collect", unit="sim s")

    def on_frame(w: World) -> None:
        t_us = w.t_us
        gcs.poll(t_us)
        if takeoff["done"] is None and gcs.said("Takeoff complete") is not None:
            takeoff["done"] = t_us
            assert holder.stage is not None
            holder.stage.start(t_us)  # the plan's clock starts now
        if not gcs.armed and takeoff["sent"] is None and t_us % 1_000_000 < w.frame_dt_us:
            gcs.arm()  # once a second until armed (the estimator may still be aligning)
        if gcs.armed and takeoff["sent"] is None:
            gcs.takeoff(cfg.hover_alt_m)
            takeoff["sent"] = t_us
        if bar is not None and t_us % 1_000_000 < w.frame_dt_us:
            bar.update(1)

    def done(w: World) -> bool:
        t0 = takeoff["done"]
        return t0 is not None and w.t_us >= t0 + (plan.end_s + 1.0) * 1e6

    try:
        result = run_lockstep(
            world, link, until_t_us=round(budget_s * 1e6), should_stop=done, on_frame=on_frame
        )
    finally:
        vehicle.close()
        world.close()
        if bar is not None:
            bar.close()
    _, runs = read_truth_log(truth_dir)
    run = runs[1]
    airborne = -run["d"] > 0.3
    radius = np.hypot(run["n"], run["e"])
    takeoff_us = takeoff["done"]
    res = CollectResult(
        flight_logs=sorted(log_dir.glob("sys1_flight*.usflog")),
        truth_dir=truth_dir,
        sim_s=result.sim_s,
        wall_s=result.wall_s,
        takeoff_s=None if takeoff_us is None else takeoff_us / 1e6,
        excitation=plan.describe(),
        max_radius_m=float(radius.max()),
        field_radius_m=radius_m,
        min_alt_m=float((-run["d"][airborne]).min()) if airborne.any() else math.nan,
        max_alt_m=float(-run["d"].min()),
        crashes=[c.as_dict() for c in result.crashes],
    )
    (out_dir / "collect.json").write_text(
        json.dumps({"config": asdict(cfg), "result": res.to_json()}, indent=1)
    )
    return res
