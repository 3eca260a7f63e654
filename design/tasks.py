"""The paper's tasks (docs/reference.md, "The paper's tasks in SI units"): seeded task instances and
their fitness, on batches of flights. One home for eq. 1 and eq. 2: the learned-model simulator
and the JSBSim evaluation both score with `Episode`.

Timestep: the autopilot's control step, 0.01 s (100 Hz HAL frames), so N = 1000 steps is 10 s
of flight (horizons are given in seconds and steps everywhere).

Waypoint task (eq. 1). With a the previous waypoint (the start at first), b the next one,
s the position's projection on the segment a -> b (m) and d the distance from the line a-b, each
step scores

    r_t = w_h(d) * (s_t - s_{t-1}) / dt  -  K_ALT * |z_t - z_b|  -  K_HEADING * |psi_t - psi_ref|
    w_h(d) = 1 / (1 + (d / D_W)^3)    (1 on the straight path, decaying with the cube of d)

and eq. 1 is the mean of r_t over the N steps (m/s: weighted progress rate less penalties).
A waypoint is visited within VISIT_RADIUS_M of the centre of gravity; the chain then goes on from
it. The paper gives the form, not the weights: K_ALT, K_HEADING and D_W are ours.

Velocity task (eq. 2): from hover, the commanded velocity (in the axes of the reference heading,
z down) changes by a random increment in [-1.07, 1.07] m/s per axis, its norm capped at
3.05 m/s, held for a random 12..350 steps; eq. 2 is the mean over N steps of |v - v_c|^2
(m^2/s^2). `speed_scale` scales increments and cap to an airframe's envelope (1 for the
XCell-60 of the paper, COAX_VELOCITY_SCALE for the toy coax).

Robustness (the learned model only; "reality" brings its own): `start_speed_mps` starts each
instance with a random velocity (uniform per NED axis in +-start_speed_mps) instead of at rest,
as the vehicle is handed to the network while still climbing out of its take-off; and
`model_spread` scales every identified coefficient but the constant terms by its own factor
1 + U(-model_spread, model_spread) per instance, so a network must fly a family of helicopters
around the identified one rather than the one model exactly.

A flight that is lost (non-finite state, tilt past LOST_TILT_RAD or speed past LOST_SPEED_MPS;
only a simulation can do this) scores LOST_PENALTY every remaining step (waypoint task) or
LOST_VEL_ERR_M2PS2 (velocity task), so divergence is never rewarded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from design.model import COEFF_NAMES

N_STEPS = 1000
DT_S = 0.01
WAYPOINT_SPACING_M = 5.33  # 17.5 ft mean spacing
VISIT_RADIUS_M = 0.305  # 1 ft
D_W_M = 1.0
K_ALT_PER_S = 1.0
K_HEADING_MPS_PER_RAD = 0.5
VEL_INCREMENT_MPS = 1.07  # 3.5 ft/s
VEL_CAP_MPS = 3.05  # 10 ft/s
HOLD_STEPS = (12, 350)
COAX_VELOCITY_SCALE = 0.3  # the toy's envelope: increments 0.32 m/s, cap 0.92 m/s
LOST_TILT_RAD = math.radians(80.0)
LOST_SPEED_MPS = 15.0
LOST_PENALTY = 10.0
LOST_VEL_ERR_M2PS2 = 10.0
TASK_NAMES = ("waypoint", "velocity")

# Where instances start and stay: inside the 12 m arena, 1..3 m above the floor.
START_NED_M = np.array([0.0, 0.0, -1.5])
ARENA_RADIUS_M = 5.0
ALT_RANGE_M = (1.0, 3.0)


@dataclass(frozen=True)
class TaskConfig:
    task: str = "waypoint"
    n_steps: int = N_STEPS
    dt_s: float = DT_S
    speed_scale: float = 1.0
    waypoints: int = 6  # chain length per instance (more than 10 s can reach)
    start_speed_mps: float = 0.0  # robustness: random start velocity per axis (model only)
    model_spread: float = 0.0  # robustness: relative spread of the model's coefficients

    def __post_init__(self) -> None:
        if self.task not in TASK_NAMES:
            raise ValueError(f"task {self.task!r}: expected one of {TASK_NAMES}")
        if self.n_steps < 1 or not self.dt_s > 0 or not 0 < self.speed_scale <= 1.0:
            raise ValueError(f"bad task config {self}")
        if not 0.0 <= self.start_speed_mps <= 3.0 or not 0.0 <= self.model_spread < 1.0:
            raise ValueError(
                f"start_speed_mps must be 0..3 m/s and model_spread 0..1, got "
                f"{self.start_speed_mps}, {self.model_spread}"
            )


@dataclass(frozen=True)
class TaskInstances:
    """K seeded instances. start_ned_m (K, 3), yaw_ref_rad (K,); waypoint task: waypoints
    (K, M, 3) NED; velocity task: commands (K, N, 3), the commanded NED velocity per step.
    Robustness draws (None where the config asks for none): start_vel_ned_mps (K, 3),
    coeff_scale (K, n_coefficients), the factor on each model coefficient."""

    config: TaskConfig
    start_ned_m: np.ndarray
    yaw_ref_rad: np.ndarray
    waypoints: np.ndarray | None = None
    commands: np.ndarray | None = None
    start_vel_ned_mps: np.ndarray | None = None
    coeff_scale: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.start_ned_m)


def make_instances(config: TaskConfig, seed: int, k: int) -> TaskInstances:
    """k fresh instances from the seed (the same seed always gives the same instances)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7A5C]))
    yaw = rng.uniform(-math.pi, math.pi, k)
    start = np.tile(START_NED_M, (k, 1))
    robust = _robustness(config, seed, k)
    if config.task == "waypoint":
        chains = np.stack([_chain(rng, START_NED_M, config.waypoints) for _ in range(k)])
        return TaskInstances(config, start, yaw, waypoints=chains, **robust)
    cmds = np.stack([_velocity_schedule(rng, config, y) for y in yaw])
    return TaskInstances(config, start, yaw, commands=cmds, **robust)


def _robustness(config: TaskConfig, seed: int, k: int) -> dict[str, np.ndarray | None]:
    """The robustness draws, from their own stream (the chains do not depend on them)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7A5D]))
    vel = None
    if config.start_speed_mps > 0:
        vel = rng.uniform(-config.start_speed_mps, config.start_speed_mps, (k, 3))
    scale = None
    if config.model_spread > 0:
        scale = 1.0 + rng.uniform(-config.model_spread, config.model_spread, (k, len(COEFF_NAMES)))
        scale[:, [i for i, n in enumerate(COEFF_NAMES) if n.endswith(":1")]] = 1.0
    return {"start_vel_ned_mps": vel, "coeff_scale": scale}


def _chain(rng: np.random.Generator, start: np.ndarray, m: int) -> np.ndarray:
    """m waypoints, spacing uniform in 0.5..1.5 of the mean, inside the arena volume."""
    out: list[np.ndarray] = []
    here = start
    while len(out) < m:
        dist = WAYPOINT_SPACING_M * rng.uniform(0.5, 1.5)
        heading = rng.uniform(-math.pi, math.pi)
        climb = rng.uniform(-0.3, 0.3)
        step = dist * np.array([math.cos(heading), math.sin(heading), climb])
        step *= dist / np.linalg.norm(step)
        cand = here + step
        inside = math.hypot(cand[0], cand[1]) <= ARENA_RADIUS_M
        if inside and ALT_RANGE_M[0] <= -cand[2] <= ALT_RANGE_M[1]:
            out.append(cand)
            here = cand
    return np.array(out)


def _velocity_schedule(rng: np.random.Generator, config: TaskConfig, yaw: float) -> np.ndarray:
    scale = config.speed_scale
    cmds = np.empty((config.n_steps, 3))
    v = np.zeros(3)  # in the heading axes
    k = 0
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    first = True
    while k < config.n_steps:
        hold = int(rng.integers(HOLD_STEPS[0], HOLD_STEPS[1] + 1))
        if not first:
            v = v + scale * VEL_INCREMENT_MPS * rng.uniform(-1.0, 1.0, 3)
            norm = float(np.linalg.norm(v))
            cap = scale * VEL_CAP_MPS
            if norm > cap:
                v *= cap / norm
        first = False  # from hover: the first hold commands zero
        cmds[k : k + hold] = rot @ v
        k += hold
    return cmds


class Episode:
    """Scores B flights of the instances (flight b flies instance b % K, so a population of P
    laid out as (P, K) flattens to B = P*K) step by step; `target()` is what the controller is
    asked for now (the waypoint, or the commanded velocity)."""

    def __init__(self, instances: TaskInstances, batch: int, heading_only: bool = False) -> None:
        k = len(instances)
        if batch % k:
            raise ValueError(f"batch {batch} is not a multiple of the {k} instances")
        self.inst = instances
        self.cfg = instances.config
        self.idx = np.arange(batch) % k
        self.heading_only = heading_only
        self.yaw_ref = instances.yaw_ref_rad[self.idx]
        self.t = 0
        self.total = np.zeros(batch)
        self.lost = np.zeros(batch, dtype=bool)
        self.visited = np.zeros(batch, dtype=int)
        self.lost_value = -LOST_PENALTY if self.cfg.task == "waypoint" else -LOST_VEL_ERR_M2PS2
        if self.cfg.task == "waypoint":
            assert instances.waypoints is not None
            self.wps = instances.waypoints[self.idx]  # (B, M, 3)
            self.seg_start = instances.start_ned_m[self.idx].copy()
            self._target = self.wps[:, 0].copy()
            self._unit = np.zeros((batch, 3))
            self._new_segments(np.ones(batch, dtype=bool))
            self._s_prev = np.zeros(batch)
        else:
            assert instances.commands is not None
            self._commands = instances.commands[self.idx]  # (B, N, 3)

    def _new_segments(self, rows: np.ndarray) -> None:
        ab = self._target[rows] - self.seg_start[rows]
        length = np.maximum(np.linalg.norm(ab, axis=-1), 1e-9)
        self._unit[rows] = ab / length[:, None]

    def target(self) -> np.ndarray:
        """(B, 3): the next waypoint (NED, m) or the commanded velocity (NED, m/s)."""
        if self.cfg.task == "waypoint":
            return self._target
        return self._commands[:, min(self.t, self.cfg.n_steps - 1)]

    def step(self, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray, euler_rad: np.ndarray) -> None:
        """Score the state reached after step t (arrays (B, 3))."""
        pos, vel = np.asarray(pos_ned_m), np.asarray(vel_ned_mps)
        cos_tilt = np.cos(euler_rad[:, 0]) * np.cos(euler_rad[:, 1])
        speed2 = np.sum(vel * vel, axis=-1)
        # NaN compares False: a non-finite state fails both "ok" tests.
        ok = (cos_tilt >= _COS_LOST_TILT) & (speed2 <= LOST_SPEED_MPS**2) & np.isfinite(pos[:, 0])
        self.lost |= ~ok
        psi_err = np.abs(np.remainder(euler_rad[:, 2] - self.yaw_ref + math.pi, _TWO_PI) - math.pi)
        if self.heading_only:
            reward = -K_HEADING_MPS_PER_RAD * psi_err
        elif self.cfg.task == "waypoint":
            reward = self._waypoint_reward(pos, psi_err)
        else:
            err = vel - self.target()
            reward = -np.sum(err * err, axis=-1)
        self.total += np.where(self.lost | np.isnan(reward), self.lost_value, reward)
        self.t += 1

    def _waypoint_reward(self, pos: np.ndarray, psi_err: np.ndarray) -> np.ndarray:
        b = self._target
        rel = pos - self.seg_start
        s = np.sum(rel * self._unit, axis=-1)
        perp = np.sqrt(np.maximum(np.sum(rel * rel, axis=-1) - s * s, 0.0))
        w_h = 1.0 / (1.0 + (perp / D_W_M) ** 3)
        progress = w_h * (s - self._s_prev) / self.cfg.dt_s
        reward = (
            progress - K_ALT_PER_S * np.abs(pos[:, 2] - b[:, 2]) - K_HEADING_MPS_PER_RAD * psi_err
        )
        to_b = pos - b
        reached = np.sum(to_b * to_b, axis=-1) <= VISIT_RADIUS_M**2
        reached &= ~self.lost & (self.visited < self.wps.shape[1])
        if reached.any():
            # The chain goes on from the waypoint just visited (the last one stays the target).
            self.seg_start[reached] = b[reached]
            self.visited[reached] += 1
            nxt = np.minimum(self.visited[reached], self.wps.shape[1] - 1)
            self._target[reached] = self.wps[np.flatnonzero(reached), nxt]
            self._new_segments(reached)
            s = np.where(reached, np.sum((pos - self.seg_start) * self._unit, axis=-1), s)
        self._s_prev = s
        return reward

    def fitness(self) -> np.ndarray:
        """(B,) to maximise: eq. 1 (waypoint), -eq. 2 (velocity), -heading term (bootstrap)."""
        return self.total / max(self.t, 1)


_COS_LOST_TILT = math.cos(LOST_TILT_RAD)
_TWO_PI = 2.0 * math.pi


def eq2_of(fitness: np.ndarray) -> np.ndarray:
    """Eq. 2 (mean squared velocity error, m^2/s^2) from the velocity task's fitness."""
    return -np.asarray(fitness)
