"""Seeded SITL flights recorded with the truth beside the sensor data, for estimator evaluation.

One sitl.world.World holds all the Monte Carlo runs: N helicopters on a grid, each its own seeded
airframe variation, IMU (turn-on biases, noise, bias walk), magnetometer, sonar and mocap noise —
N independent realisations stepped in one simulated clock, their sensors sampled by the world's
vectorised sensor bank. Every vehicle is flown by the baseline CascadedPid on its own truth (so
every run flies the same manoeuvre whatever the estimator under test does) through the same
relative schedule: still on the floor (the estimator's ground alignment), take-off to 1.5 m,
then a horizontal figure-of-eight with a yaw sweep.

Arrays are indexed [vehicle, frame]; the frame rate is the HAL's (100 Hz). Mocap samples carry
their capture time and the frame at which they were delivered (capture + latency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control import CONTROL_PARAMS, CascadedPid
from autopilot.hal import ActuatorFrame
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from sitl.scenario import Scenario
from sitl.truth import perfect_nav
from sitl.world import World

STILL_S = 1.5  # on the floor, motors idle: the estimator aligns on these samples
TAKEOFF_S = 2.5  # climb to the hover height and settle
HOVER_DOWN_M = -1.5  # NED down of the hover, 1.5 m above the floor
FIGURE_RADIUS_M = 0.8  # the figure-of-eight's half width (the grid's corners stay tracked)
FIGURE_PERIOD_S = 8.0
YAW_AMPLITUDE_RAD = 1.2  # yaw sweeps +-69 deg: the horizontal accel biases become observable
YAW_PERIOD_S = 6.0


@dataclass(frozen=True)
class MocapTrack:
    """One vehicle's delivered mocap samples, in order: capture_t_us (M,) int64,
    delivered_frame (M,) int (HAL frame index at which the sample is handed to the estimator),
    pos_ned_m (M, 3), q_ned_frd (M, 4)."""

    capture_t_us: np.ndarray
    delivered_frame: np.ndarray
    pos_ned_m: np.ndarray
    q_ned_frd: np.ndarray


@dataclass(frozen=True)
class FlightRecord:
    """N seeded flights of the same schedule, shape [N, K] per frame (K HAL frames).

    t_us (K,): sim time of each frame. Truth: pos_ned_m, vel_ned_mps (N, K, 3), q_ned_frd
    (N, K, 4), omega_frd_radps (N, K, 3); the IMU's own biases at each frame gyro_bias_radps,
    accel_bias_mps2 (N, K, 3). Sensors: gyro_frd_radps, accel_frd_mps2 (N, K, 3), mag_frd_gauss
    (N, K, 3) NaN where not sampled, sonar_range_m (N, K) NaN where no echo. mocap: one
    MocapTrack per vehicle. preset: the IMU preset; seed: the world seed.
    """

    preset: str
    seed: int
    t_us: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    q_ned_frd: np.ndarray
    omega_frd_radps: np.ndarray
    gyro_bias_radps: np.ndarray
    accel_bias_mps2: np.ndarray
    gyro_frd_radps: np.ndarray
    accel_frd_mps2: np.ndarray
    mag_frd_gauss: np.ndarray
    sonar_range_m: np.ndarray
    mocap: tuple[MocapTrack, ...]

    @property
    def n_runs(self) -> int:
        return int(self.pos_ned_m.shape[0])

    @property
    def n_frames(self) -> int:
        return int(self.t_us.shape[0])


def schedule_offset(t_s: float) -> tuple[np.ndarray | None, float]:
    """The setpoint of the schedule at t_s relative to a vehicle's start point: (offset NED m,
    yaw rad about the start yaw), or (None, 0) while still on the floor."""
    if t_s < STILL_S:
        return None, 0.0
    s = t_s - STILL_S
    if s < TAKEOFF_S:
        return np.array([0.0, 0.0, HOVER_DOWN_M]), 0.0
    s -= TAKEOFF_S
    # Ramped in over one period so the step from hover is gentle.
    ramp = min(s / FIGURE_PERIOD_S, 1.0)
    w = 2.0 * math.pi / FIGURE_PERIOD_S
    north = FIGURE_RADIUS_M * ramp * math.sin(w * s)
    east = FIGURE_RADIUS_M * ramp * math.sin(2.0 * w * s) / 2.0
    yaw = YAW_AMPLITUDE_RAD * ramp * math.sin(2.0 * math.pi * s / YAW_PERIOD_S)
    return np.array([north, east, HOVER_DOWN_M]), yaw


def imu_biases(world: World) -> tuple[np.ndarray, np.ndarray]:
    """Each vehicle's current true IMU biases (gyro rad/s, accel m/s^2), each (N, 3), from the
    world's sensor bank."""
    both = np.asarray(world.sensors.imu_bias)
    return both[:, :3].copy(), both[:, 3:6].copy()


def record_flights(
    n_runs: int, duration_s: float, preset: str = "mpu6000", seed: int = 1
) -> FlightRecord:
    """Fly n_runs seeded helicopters (one World, seed `seed`) for duration_s of sim time with
    sensor preset `preset` ("mpu6000" or "memsense"); returns the FlightRecord."""
    if n_runs < 1:
        raise ValueError(f"n_runs must be >= 1, got {n_runs}")
    if not duration_s > STILL_S:
        raise ValueError(f"duration_s must exceed the {STILL_S} s still start, got {duration_s}")
    scenario = Scenario(name="estimator_eval", seed=seed, sensor_preset=preset).with_vehicles(
        n_runs, spacing_m=1.5
    )
    world = World(scenario)
    try:
        return _fly(world, scenario, duration_s, preset, seed)
    finally:
        world.close()


def _fly(
    world: World, scenario: Scenario, duration_s: float, preset: str, seed: int
) -> FlightRecord:
    ids = list(world.vehicles)
    n = len(ids)
    dt_s = 1.0 / scenario.frame_hz
    k_frames = round(duration_s * scenario.frame_hz)
    params = ParamRegistry(CONTROL_PARAMS)
    controllers = [CascadedPid(params) for _ in ids]
    starts = [np.array(world.vehicles[i].spec.start_ned_m) for i in ids]
    yaw0 = [math.radians(world.vehicles[i].spec.yaw_deg) for i in ids]

    def zeros(*shape: int) -> np.ndarray:
        return np.zeros((n, k_frames, *shape))

    out = {name: zeros(3) for name in ("pos", "vel", "omega", "gb", "ab", "gyro", "accel", "mag")}
    q_arr = zeros(4)
    sonar = np.full((n, k_frames), np.nan)
    out["mag"][:] = np.nan
    t_us = np.zeros(k_frames, dtype=np.int64)
    mocap: list[list[tuple[int, int, np.ndarray, np.ndarray]]] = [[] for _ in ids]
    index = {sysid: j for j, sysid in enumerate(ids)}
    for k in range(k_frames):
        t_us[k] = world.t_us
        truths = world.truths()
        # The bias each sample carries is the one before this frame's walk step.
        out["gb"][:, k], out["ab"][:, k] = imu_biases(world)
        frames = world.sense()
        for sample in world.mocap.poll(world.t_us):
            mocap[index[sample.sysid]].append(
                (sample.capture_t_us, k, np.array(sample.pos_ned_m), np.array(sample.q_ned_frd))
            )
        offset, yaw_rel = schedule_offset(k * dt_s)
        actuators: dict[int, ActuatorFrame] = {}
        for j, sysid in enumerate(ids):
            tr, fr = truths[sysid], frames[sysid]
            out["pos"][j, k], out["vel"][j, k] = tr.pos_ned_m, tr.vel_ned_mps
            q_arr[j, k], out["omega"][j, k] = tr.q_ned_frd, tr.omega_frd_radps
            out["gyro"][j, k], out["accel"][j, k] = fr.gyro_frd_radps, fr.accel_frd_mps2
            if fr.mag_frd_gauss is not None:
                out["mag"][j, k] = fr.mag_frd_gauss
            if fr.sonar_range_m is not None:
                sonar[j, k] = fr.sonar_range_m
            if offset is None:
                sp = Setpoint(idle=True)
            else:
                sp = Setpoint(pos_ned_m=starts[j] + offset, yaw_rad=yaw0[j] + yaw_rel)
            actuators[sysid] = controllers[j].update(sp, perfect_nav(tr), dt_s)
        crashes = world.advance(actuators)
        if crashes:
            raise RuntimeError(f"evaluation flight crashed: {crashes[0]}")
    tracks = tuple(
        MocapTrack(
            np.array([m[0] for m in samples], dtype=np.int64),
            np.array([m[1] for m in samples], dtype=np.int64),
            np.array([m[2] for m in samples]).reshape(-1, 3),
            np.array([m[3] for m in samples]).reshape(-1, 4),
        )
        for samples in mocap
    )
    return FlightRecord(
        preset=preset,
        seed=seed,
        t_us=t_us,
        pos_ned_m=out["pos"],
        vel_ned_mps=out["vel"],
        q_ned_frd=q_arr,
        omega_frd_radps=out["omega"],
        gyro_bias_radps=out["gb"],
        accel_bias_mps2=out["ab"],
        gyro_frd_radps=out["gyro"],
        accel_frd_mps2=out["accel"],
        mag_frd_gauss=out["mag"],
        sonar_range_m=sonar,
        mocap=tracks,
    )
