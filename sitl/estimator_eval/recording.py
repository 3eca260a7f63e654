"""Seeded SITL flights recorded with the truth beside the sensor data, for estimator evaluation.

One sitl.world.World holds all the Monte Carlo runs: N helicopters on a grid, each its own seeded
airframe variation, IMU (turn-on biases, noise, bias walk), magnetometer, sonar and mocap noise —
N independent realisations stepped in one simulated clock, their sensors sampled by the world's
vectorised sensor bank. The loop is the SITL one (sitl.runner.run_lockstep); its lockstep partner
here flies every vehicle with the baseline flight control on its own truth, all of them as one
batch (so every run flies the same manoeuvre whatever the estimator under test does), through
the same relative schedule: still on the floor (the estimator's ground alignment), take-off to
1.5 m, then a horizontal figure-of-eight with a yaw sweep, and records what the world gave.

Arrays are indexed [vehicle, frame]; the frame rate is the HAL's (100 Hz). Mocap samples carry
their capture time and the frame at which they were delivered (capture + latency).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from autopilot.control import CONTROL_PARAMS, NavBatch, SetpointBatch, baseline_control
from autopilot.hal import ActuatorFrame, SensorFrame
from autopilot.params import ParamRegistry
from sitl.runner import run_lockstep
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


class _TruthPilots:
    """The lockstep partner of the evaluation flights (sitl.lockstep.Lockstep): answers each
    sensor frame with the baseline control flown on the vehicle's truth, and records the truth,
    the sensor frames, the IMU's biases and the mocap samples delivered."""

    def __init__(self, world: World, k_frames: int) -> None:
        self.world = world
        self.ids = list(world.vehicles)
        n = len(self.ids)
        self.dt_s = 1.0 / world.scenario.frame_hz
        self.control = baseline_control(ParamRegistry(CONTROL_PARAMS), n)
        self.starts = np.array([world.vehicles[i].spec.start_ned_m for i in self.ids])
        self.yaw0 = np.radians([world.vehicles[i].spec.yaw_deg for i in self.ids])

        def zeros(*shape: int) -> np.ndarray:
            return np.zeros((n, k_frames, *shape))

        self.out = {
            n: zeros(3) for n in ("pos", "vel", "omega", "gb", "ab", "gyro", "accel", "mag")
        }
        self.q = zeros(4)
        self.sonar = np.full((n, k_frames), np.nan)
        self.out["mag"][:] = np.nan
        self.t_us = np.zeros(k_frames, dtype=np.int64)
        self.mocap: list[list[tuple[int, int, np.ndarray, np.ndarray]]] = [[] for _ in self.ids]
        self._index = {sysid: j for j, sysid in enumerate(self.ids)}
        # The biases each frame's samples carry: those before its sensing walked them on.
        self._bias = imu_biases(world)
        self.k = 0

    def send_mavlink(self, packets: list[tuple[int, bytes]]) -> None:
        """The relay's messages are not needed: the raw mocap samples are recorded instead."""

    def exchange(self, frames: Mapping[int, SensorFrame]) -> dict[int, ActuatorFrame]:
        world, k, out = self.world, self.k, self.out
        self.t_us[k] = world.t_us
        truths = world.truths()
        out["gb"][:, k], out["ab"][:, k] = self._bias
        self._bias = imu_biases(world)
        for sample in world.mocap_delivered:
            self.mocap[self._index[sample.sysid]].append(
                (sample.capture_t_us, k, np.array(sample.pos_ned_m), np.array(sample.q_ned_frd))
            )
        for j, sysid in enumerate(self.ids):
            tr, fr = truths[sysid], frames[sysid]
            out["pos"][j, k], out["vel"][j, k] = tr.pos_ned_m, tr.vel_ned_mps
            self.q[j, k], out["omega"][j, k] = tr.q_ned_frd, tr.omega_frd_radps
            out["gyro"][j, k], out["accel"][j, k] = fr.gyro_frd_radps, fr.accel_frd_mps2
            if fr.mag_frd_gauss is not None:
                out["mag"][j, k] = fr.mag_frd_gauss
            if fr.sonar_range_m is not None:
                self.sonar[j, k] = fr.sonar_range_m
        offset, yaw_rel = schedule_offset(k * self.dt_s)
        n = len(self.ids)
        if offset is None:
            setpoints = SetpointBatch.make(n, idle=True)
        else:
            setpoints = SetpointBatch.make(
                n, pos_ned_m=self.starts + offset, yaw_rad=self.yaw0 + yaw_rel
            )
        nav = NavBatch.of([perfect_nav(truths[i]) for i in self.ids])
        mixed = self.control.update_batch(setpoints, nav, self.dt_s)
        self.k += 1
        return dict(zip(self.ids, mixed.frames(), strict=True))

    def close(self) -> None:
        pass


def _fly(
    world: World, scenario: Scenario, duration_s: float, preset: str, seed: int
) -> FlightRecord:
    k_frames = round(duration_s * scenario.frame_hz)
    pilots = _TruthPilots(world, k_frames)
    result = run_lockstep(
        world,
        pilots,
        should_stop=lambda w: w.frame >= k_frames or any(v.crashed for v in w.vehicles.values()),
    )
    if result.crashes:
        raise RuntimeError(f"evaluation flight crashed: {result.crashes[0]}")
    out, mocap = pilots.out, pilots.mocap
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
        t_us=pilots.t_us,
        pos_ned_m=out["pos"],
        vel_ned_mps=out["vel"],
        q_ned_frd=pilots.q,
        omega_frd_radps=out["omega"],
        gyro_bias_radps=out["gb"],
        accel_bias_mps2=out["ab"],
        gyro_frd_radps=out["gyro"],
        accel_frd_mps2=out["accel"],
        mag_frd_gauss=out["mag"],
        sonar_range_m=pilots.sonar,
        mocap=tracks,
    )
