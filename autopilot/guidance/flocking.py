"""The flocking rules of FLOCK mode: a velocity command from the neighbour table.

Olfati-Saber, "Flocking for multi-agent dynamic systems" (IEEE TAC 2006), algorithm 2, written at
the velocity level (the output is a velocity setpoint for whatever velocity controller flies):

    v = v_ref + w_off (q_ref + offset - q)            navigational feedback (gamma agent)
          + w_sep u_sep + w_coh u_coh + w_ali u_ali   Reynolds' three rules on alpha neighbours
          + w_wall u_beta                             walls, floor, ceiling, obstacles (beta)

- alpha neighbours: every fresh neighbour. With the sigma-norm |z|_s = (sqrt(1 + e|z|^2) - 1)/e
  (e = EPSILON), the bump rho_h and the action phi_a(s) = rho_h(s / r_a) sigma1(s - d_a) (d_a, r_a
  the sigma-norms of FLK_SEP_RAD and FLK_NB_RAD), the pairwise term phi_a(|q_j - q|_s) n_j with
  n_j = (q_j - q) / sqrt(1 + e|q_j - q|^2) is split into its repulsive half (separation, below
  FLK_SEP_RAD) and its attractive half (cohesion, FLK_SEP_RAD..FLK_NB_RAD); alignment is the
  velocity consensus sum a_j (v_j - v) / max(1, sum a_j), a_j = rho_h(|q_j - q|_s / r_a).
- the reference: the centroid of me and my fresh neighbours, or a leader's position (its
  velocity becomes v_ref). Free flocking (no offset commanded) pulls gently to the reference
  (FLK_W_NAV, Olfati's c1: what keeps the flock in one piece); a formation holds its offset from
  it (FLK_W_OFF; cohesion is then the formation's, the alpha cohesion is off). A group goal moves
  the reference: v_ref = the migration velocity towards it (FLK_GOAL_GAIN, at most FLK_MIG_SPD).
  A formation about the centroid keeps its reference continuous when a member leaves or joins
  (stale, lost, landed): the offsets have zero mean over the whole flock, not over the members
  left, so the bare centroid of the members would jump by the missing offsets' mean and the
  formation would then chase it for ever (all of them drifting at FLK_W_OFF times that mean).
  At each change the centroid of the old members (the departed at their last belief) minus that
  of the new is added to a bias the reference carries until the formation is commanded anew.
- beta agents (Olfati-Saber's obstacles): the arena wall (a cylinder at the fence line), the
  floor and the ceiling, and every stale neighbour (or one on the floor: no flock member) as a
  sphere of SEP_KEEPOUT plus its uncertainty about its last predicted position (a vehicle that
  lost its mocap is avoided from its last data): repulsion phi_b(s) = rho_h(s / d_b)
  (sigma1(s - d_b) - 1) away from the nearest point q_hat (unit direction, as above), plus
  velocity matching with the tangential projection p_hat (sliding along, not into).
- limits: horizontal speed FLK_SPEED_MAX, acceleration FLK_ACC_MAX (the command is slewed), the
  altitude band FLK_ALT_MIN..FLK_ALT_MAX (targets clamped into it, no climbing above it or
  sinking below it); heading by the yaw policy (hold, face the flock's velocity, fixed, face the
  reference).
- degraded: when the neighbour feed is stale (or the leader is lost) the rules ask to hold where
  the vehicle brakes to, at its own altitude layer (FLK_LAYER_DZ apart by system id) -- not to
  fly on blind.

The hard keep-out is not here: separation.py shapes this command like every mode's. Pure: arena
NED (z down, altitude = -z above the floor), SI units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.commander_api import FlockOffset, FlockReference, FlockYawPolicy
from autopilot.guidance.avoidance_status import FlockOutput
from autopilot.guidance.neighbor_belief import NeighborBelief
from autopilot.params import ParamGroup, ParamSpec

EPSILON = 0.1  # sigma-norm parameter (Olfati-Saber's value)
H_ALPHA = 0.2  # bump plateau of the neighbour interactions
H_BETA = 0.9  # bump plateau of the obstacle interactions

FLOCKING = "flocking"
HOLD_STALE = "hold: neighbours stale"
HOLD_NO_LEADER = "hold: leader lost"

FLOCK_PARAMS = ParamGroup(
    ParamSpec("FLK_W_SEP", 1.0, 0.0, 10.0, "1/s", "Separation weight (US_FLOCK_PARAMS)"),
    ParamSpec("FLK_W_ALI", 0.3, 0.0, 1.0, "1", "Alignment weight (velocity matching)"),
    ParamSpec("FLK_W_COH", 0.3, 0.0, 10.0, "1/s", "Cohesion weight"),
    ParamSpec("FLK_W_OFF", 0.8, 0.0, 5.0, "1/s", "Formation: feedback to reference + offset"),
    ParamSpec("FLK_W_NAV", 0.1, 0.0, 5.0, "1/s", "Free flocking: pull to the reference"),
    ParamSpec("FLK_SEP_RAD", 1.8, 0.5, 10.0, "m", "Separation radius: the flock's spacing"),
    ParamSpec("FLK_NB_RAD", 3.0, 1.0, 20.0, "m", "Neighbours farther than this are ignored"),
    ParamSpec("FLK_SPEED_MAX", 0.6, 0.05, 3.0, "m/s", "Speed limit of the flocking command"),
    ParamSpec("FLK_ACC_MAX", 1.0, 0.1, 5.0, "m/s2", "Acceleration limit of the command"),
    ParamSpec("FLK_MIG_SPD", 0.4, 0.05, 3.0, "m/s", "Migration speed towards the group goal"),
    ParamSpec("FLK_GOAL_GAIN", 0.5, 0.05, 5.0, "1/s", "Migration speed per m to the goal"),
    ParamSpec("FLK_W_WALL", 1.0, 0.0, 10.0, "1/s", "Weight of walls, floor, ceiling, obstacles"),
    ParamSpec("FLK_WALL_DIST", 1.5, 0.2, 5.0, "m", "Walls and obstacles repel within this"),
    ParamSpec("FLK_ALT_MIN", 1.0, 0.3, 5.5, "m", "Altitude band bottom (above the floor)"),
    ParamSpec("FLK_ALT_MAX", 3.0, 0.5, 5.8, "m", "Altitude band top (above the floor)"),
    ParamSpec("FLK_LAYER_DZ", 1.0, 0.3, 3.0, "m", "Hold layers apart, by system id, when stale"),
)

_STILL_MPS = 0.15  # slower than this the flock has no direction to face
# A neighbour lower than this is on the floor (landed, or not yet up): an obstacle, no member
# whose centroid or cohesion would pull the flock down to it.
ON_FLOOR_ALT_M = 0.3


def flock_params_problem(p: Mapping[str, float]) -> str | None:
    """Why a set of flock parameters does not hold together (each already in its range), or
    None: the flock's spacing below the hard keep-out could never be flown, and neighbours must
    count beyond the spacing for the lattice to form."""
    if p["FLK_SEP_RAD"] < p.get("SEP_KEEPOUT", 0.0):
        return f"separation radius {p['FLK_SEP_RAD']:g} m below the keep-out {p['SEP_KEEPOUT']:g} m"
    if p["FLK_NB_RAD"] <= p["FLK_SEP_RAD"]:
        return f"neighbor radius {p['FLK_NB_RAD']:g} m not beyond the separation radius"
    if p["FLK_ALT_MAX"] < p["FLK_ALT_MIN"]:
        return "altitude band top below its bottom"
    return None


# ------------------------------------------------------------------ Olfati-Saber's functions
def sigma_norm(z: np.ndarray) -> np.ndarray:
    """|z|_s = (sqrt(1 + e |z|^2) - 1) / e along the last axis (differentiable everywhere)."""
    z = np.asarray(z, dtype=float)
    return (np.sqrt(1.0 + EPSILON * np.einsum("...i,...i->...", z, z)) - 1.0) / EPSILON


def sigma_norm_of(length_m: float) -> float:
    """The sigma-norm of a distance."""
    return (math.sqrt(1.0 + EPSILON * length_m * length_m) - 1.0) / EPSILON


def bump(s: np.ndarray, h: float) -> np.ndarray:
    """rho_h: 1 on [0, h), a half cosine down to 0 on [h, 1], 0 beyond."""
    s = np.asarray(s, dtype=float)
    tail = 0.5 * (1.0 + np.cos(np.pi * (s - h) / (1.0 - h)))
    return np.where(s < h, 1.0, np.where(s <= 1.0, tail, 0.0))


def sigmoid(s: np.ndarray) -> np.ndarray:
    """sigma1(s) = s / sqrt(1 + s^2)."""
    s = np.asarray(s, dtype=float)
    return s / np.sqrt(1.0 + s * s)


def action_alpha(s: np.ndarray, d_alpha: float, r_alpha: float) -> np.ndarray:
    """phi_a(s) = rho_h(s / r_a) sigma1(s - d_a): repulsive below d_a, attractive to r_a."""
    return bump(np.asarray(s) / r_alpha, H_ALPHA) * sigmoid(np.asarray(s) - d_alpha)


def action_beta(s: np.ndarray, d_beta: float) -> np.ndarray:
    """phi_b(s) = rho_h(s / d_b)(sigma1(s - d_b) - 1): repulsive only, zero beyond d_b."""
    return bump(np.asarray(s) / d_beta, H_BETA) * (sigmoid(np.asarray(s) - d_beta) - 1.0)


# ------------------------------------------------------------------ configuration and inputs
@dataclass(frozen=True, slots=True)
class FlockConfig:
    """FLOCK_PARAMS in SI units, with the keep-out (obstacle size) and the arena (fence)."""

    w_sep: float
    w_ali: float
    w_coh: float
    w_off: float
    w_nav: float
    sep_radius_m: float
    nb_radius_m: float
    speed_max_mps: float
    accel_max_mps2: float
    migrate_mps: float
    goal_gain: float
    w_wall: float
    wall_dist_m: float
    alt_min_m: float
    alt_max_m: float
    layer_dz_m: float
    keep_out_m: float
    arena_radius_m: float  # the fence line: GF_RADIUS - GF_MARGIN
    arena_height_m: float  # GF_MAX_ALT - GF_MARGIN

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> FlockConfig:
        """p: FLOCK_PARAMS with the keep-out (SEP_KEEPOUT) and the fence (GF_*) beside them, as
        the commander's parameters hold them."""
        margin = p["GF_MARGIN"]
        return cls(
            w_sep=p["FLK_W_SEP"],
            w_ali=p["FLK_W_ALI"],
            w_coh=p["FLK_W_COH"],
            w_off=p["FLK_W_OFF"],
            w_nav=p["FLK_W_NAV"],
            sep_radius_m=p["FLK_SEP_RAD"],
            nb_radius_m=p["FLK_NB_RAD"],
            speed_max_mps=p["FLK_SPEED_MAX"],
            accel_max_mps2=p["FLK_ACC_MAX"],
            migrate_mps=p["FLK_MIG_SPD"],
            goal_gain=p["FLK_GOAL_GAIN"],
            w_wall=p["FLK_W_WALL"],
            wall_dist_m=p["FLK_WALL_DIST"],
            alt_min_m=p["FLK_ALT_MIN"],
            alt_max_m=max(p["FLK_ALT_MAX"], p["FLK_ALT_MIN"]),
            layer_dz_m=p["FLK_LAYER_DZ"],
            keep_out_m=p["SEP_KEEPOUT"],
            arena_radius_m=p["GF_RADIUS"] - margin,
            arena_height_m=p["GF_MAX_ALT"] - margin,
        )


# ------------------------------------------------------------------ the terms
def reynolds_terms(
    pos_ned_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    members: Sequence[NeighborBelief],
    cfg: FlockConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(separation, cohesion, alignment), each shape (3,), before their weights (module doc)."""
    zero = np.zeros(3)
    if not members:
        return zero, zero.copy(), zero.copy()
    q = np.array([m.pos_ned_m for m in members]) - pos_ned_m
    v = np.array([m.vel_ned_mps for m in members]) - np.where(
        np.isfinite(vel_ned_mps), vel_ned_mps, 0.0
    )
    s = sigma_norm(q)
    d_a, r_a = sigma_norm_of(cfg.sep_radius_m), sigma_norm_of(cfg.nb_radius_m)
    phi = action_alpha(s, d_a, r_a)
    n = q / np.maximum(np.linalg.norm(q, axis=1), 1e-9)[:, None]
    separation = (np.minimum(phi, 0.0)[:, None] * n).sum(axis=0)
    cohesion = (np.maximum(phi, 0.0)[:, None] * n).sum(axis=0)
    a = bump(s / r_a, H_ALPHA)
    alignment = (a[:, None] * v).sum(axis=0) / max(1.0, float(a.sum()))
    return separation, cohesion, alignment


def _bump_scalar(s: float, h: float) -> float:
    """bump() for one number (the hot path of the beta agents)."""
    if s < h:
        return 1.0
    if s > 1.0:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * (s - h) / (1.0 - h)))


def _beta_term(
    q_hat: np.ndarray, p_hat: np.ndarray, pos: np.ndarray, vel: np.ndarray, d_beta: float
) -> np.ndarray:
    """Olfati-Saber's beta-agent term for one virtual agent at q_hat moving with p_hat."""
    z = q_hat - pos
    dist = math.sqrt(float(z @ z))
    s = sigma_norm_of(dist)
    b = _bump_scalar(s / d_beta, H_BETA)
    if b == 0.0:
        return np.zeros(3)
    phi = b * (float(sigmoid(np.array(s - d_beta))) - 1.0)
    return phi * z / max(dist, 1e-9) + b * (p_hat - vel)


def _plane_agent(
    pos: np.ndarray, vel: np.ndarray, normal_in: np.ndarray, point: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """q_hat, p_hat on a plane (through point, unit normal pointing into the free space)."""
    return pos - float((pos - point) @ normal_in) * normal_in, vel - float(vel @ normal_in) * (
        normal_in
    )


_DOWN = np.array([0.0, 0.0, 1.0])


def virtual_agents(
    pos_ned_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    obstacles: Sequence[NeighborBelief],
    cfg: FlockConfig,
) -> np.ndarray:
    """Sum of the beta terms (before FLK_W_WALL): the arena wall (the tangent plane of the
    cylinder nearest the vehicle), the floor, the ceiling and the stale neighbours as spheres.
    Agents farther than FLK_WALL_DIST do not act (the bump is zero there) and are skipped."""
    pos = np.asarray(pos_ned_m, dtype=float)
    vel = np.where(np.isfinite(vel_ned_mps), vel_ned_mps, 0.0)
    reach = cfg.wall_dist_m
    d_b = sigma_norm_of(reach)
    total = np.zeros(3)
    r = math.hypot(pos[0], pos[1])
    if r > 1e-6 and cfg.arena_radius_m - r < reach:
        out = np.array([pos[0] / r, pos[1] / r, 0.0])
        total += _beta_term(*_plane_agent(pos, vel, -out, out * cfg.arena_radius_m), pos, vel, d_b)
    alt = -float(pos[2])
    if alt < reach:  # the floor, z = 0
        total += _beta_term(*_plane_agent(pos, vel, -_DOWN, np.zeros(3)), pos, vel, d_b)
    if cfg.arena_height_m - alt < reach:  # the ceiling
        ceiling = np.array([0.0, 0.0, -cfg.arena_height_m])
        total += _beta_term(*_plane_agent(pos, vel, _DOWN, ceiling), pos, vel, d_b)
    for ob in obstacles:
        away = pos - ob.pos_ned_m
        dist = math.sqrt(float(away @ away))
        radius = cfg.keep_out_m + ob.uncertainty_m
        if dist - radius >= reach:
            continue
        a = away / dist if dist > 1e-6 else np.array([1.0, 0.0, 0.0])
        if dist <= radius:
            # Inside the sphere: its surface point is the nearest agent, straight outward.
            total += _beta_term(ob.pos_ned_m + a * radius, np.zeros(3), pos, vel, d_b)
            continue
        mu = radius / dist
        q_hat = mu * pos + (1.0 - mu) * ob.pos_ned_m
        total += _beta_term(q_hat, mu * (vel - float(vel @ a) * a), pos, vel, d_b)
    return total


def reference_of(
    own_sysid: int,
    pos_ned_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    members: Sequence[NeighborBelief],
    formation: FlockOffset | None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """(position, velocity) of the reference (free flocking, formation None: the centroid);
    None when it is a leader we cannot see."""
    own_vel = np.where(np.isfinite(vel_ned_mps), vel_ned_mps, 0.0)
    if formation is not None and formation.reference is FlockReference.LEADER:
        if formation.leader_sysid == own_sysid:
            return np.asarray(pos_ned_m, dtype=float), own_vel
        leader = next((m for m in members if m.sysid == formation.leader_sysid), None)
        if leader is None:
            return None
        return leader.pos_ned_m, leader.vel_ned_mps
    points = np.array([pos_ned_m, *[m.pos_ned_m for m in members]])
    vels = np.array([own_vel, *[m.vel_ned_mps for m in members]])
    return points.mean(axis=0), vels.mean(axis=0)


def migration_velocity(
    reference_ned_m: np.ndarray, goal_ned_m: np.ndarray | None, cfg: FlockConfig
) -> np.ndarray:
    """The reference's velocity towards the group goal: FLK_GOAL_GAIN per metre, at most
    FLK_MIG_SPD (zero without a goal)."""
    if goal_ned_m is None:
        return np.zeros(3)
    goal = clamp_to_band(np.asarray(goal_ned_m, dtype=float), cfg)
    v = cfg.goal_gain * (goal - reference_ned_m)
    speed = float(np.linalg.norm(v))
    return v * (cfg.migrate_mps / speed) if speed > cfg.migrate_mps else v


def clamp_to_band(point_ned_m: np.ndarray, cfg: FlockConfig) -> np.ndarray:
    """The point with its altitude clamped into the band."""
    out = np.array(point_ned_m, dtype=float)
    out[2] = -min(max(-out[2], cfg.alt_min_m), cfg.alt_max_m)
    return out


def layer_altitude_m(sysid: int, cfg: FlockConfig) -> float:
    """The altitude of this vehicle's hold layer: layers FLK_LAYER_DZ apart in the band."""
    layers = max(1, int((cfg.alt_max_m - cfg.alt_min_m) / cfg.layer_dz_m + 1e-9) + 1)
    return cfg.alt_min_m + ((sysid - 1) % layers) * cfg.layer_dz_m


def _limit(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


class FlockRules:
    """The rules with their state (the slewed command, the heading, the hold point)."""

    def __init__(self, own_sysid: int, yaw_rad: float = 0.0) -> None:
        self.own_sysid = own_sysid
        self._cmd = np.zeros(3)
        self._yaw_entry = yaw_rad
        self._yaw = yaw_rad
        self._hold: np.ndarray | None = None
        # The centroid reference's continuity (module doc): the formation and the members it
        # was last computed over, and the bias carried since.
        self._formation: FlockOffset | None = None
        self._members: frozenset[int] | None = None
        self._bias = np.zeros(3)

    def reset(self, vel_ned_mps: np.ndarray, yaw_rad: float) -> None:
        """Entering FLOCK: the command starts from the vehicle's velocity, the held heading from
        its heading."""
        self._cmd = np.where(np.isfinite(vel_ned_mps), vel_ned_mps, 0.0).astype(float)
        self._yaw_entry = self._yaw = yaw_rad
        self._hold = None
        self._formation = None
        self._members = None
        self._bias = np.zeros(3)

    @property
    def reference_bias_ned_m(self) -> np.ndarray:
        """What the centroid reference carries for members that left or joined (module doc)."""
        return self._bias.copy()

    def _continuous_reference(
        self,
        pos: np.ndarray,
        members: Sequence[NeighborBelief],
        neighbors: Sequence[NeighborBelief],
        formation: FlockOffset | None,
    ) -> np.ndarray:
        """The bias for a formation about the centroid, updated for a change of members."""
        if formation is None or formation.reference is FlockReference.LEADER:
            self._formation, self._members, self._bias = formation, None, np.zeros(3)
            return self._bias
        ids = frozenset(m.sysid for m in members)
        if formation is not self._formation:
            # A new formation (each accepted command is a new object): its offsets are zero-mean
            # over the vehicles it is sent to now.
            self._formation, self._members, self._bias = formation, ids, np.zeros(3)
        elif self._members is not None and ids != self._members:
            old = [n for n in neighbors if n.sysid in self._members]
            before = np.mean([pos, *[n.pos_ned_m for n in old]], axis=0)
            after = np.mean([pos, *[m.pos_ned_m for m in members]], axis=0)
            self._bias = self._bias + (before - after)
            self._members = ids
        return self._bias

    def step(
        self,
        dt_s: float,
        pos_ned_m: np.ndarray,
        vel_ned_mps: np.ndarray,
        neighbors: Sequence[NeighborBelief],
        feed_fresh: bool,
        formation: FlockOffset | None,
        goal_ned_m: np.ndarray | None,
        cfg: FlockConfig,
    ) -> FlockOutput:
        """One step. feed_fresh: the relay's neighbour frames still arrive (the last one is not
        stale); without them every neighbour is of unknown whereabouts. formation: the commanded
        offset, None for free flocking (the centroid as reference, the heading held)."""
        pos = np.asarray(pos_ned_m, dtype=float)
        vel = np.where(np.isfinite(vel_ned_mps), vel_ned_mps, 0.0)
        members = [n for n in neighbors if not n.stale and -n.pos_ned_m[2] >= ON_FLOOR_ALT_M]
        obstacles = [n for n in neighbors if n.stale or -n.pos_ned_m[2] < ON_FLOOR_ALT_M]
        nearest = min(
            (float(np.linalg.norm(n.pos_ned_m - pos)) for n in neighbors), default=math.nan
        )
        age = max((n.age_s for n in neighbors if not n.stale), default=math.nan)
        heard = sum(1 for n in neighbors if not n.stale)
        stale = len(neighbors) - heard
        nan3 = np.full(3, math.nan)
        ref = reference_of(self.own_sysid, pos, vel, members, formation) if feed_fresh else None
        if ref is None:
            state = HOLD_STALE if not feed_fresh else HOLD_NO_LEADER
            if self._hold is None:
                self._hold = pos.copy()
                self._hold[2] = -layer_altitude_m(self.own_sysid, cfg)
            self._cmd = np.zeros(3)
            return FlockOutput(
                state, np.zeros(3), self._hold.copy(), self._yaw, nan3, nan3, math.nan,
                heard, stale, nearest, age,
            )  # fmt: skip
        self._hold = None
        ref_pos, ref_vel = ref
        ref_pos = ref_pos + self._continuous_reference(pos, members, neighbors, formation)
        follower = (
            formation is not None
            and formation.reference is FlockReference.LEADER
            and formation.leader_sysid != self.own_sysid
        )
        v_ref = ref_vel if follower else migration_velocity(ref_pos, goal_ned_m, cfg)
        sep, coh, ali = reynolds_terms(pos, vel, members, cfg)
        if formation is not None:
            target = clamp_to_band(ref_pos + formation.offset_ned_m, cfg)
            nav = cfg.w_off * (target - pos)
            coh = np.zeros(3)  # the formation holds the flock together
            offset_error = float(np.linalg.norm(target - pos))
        else:
            target = clamp_to_band(ref_pos, cfg)
            nav = cfg.w_nav * (target - pos)
            offset_error = math.nan
        wanted = (
            v_ref
            + nav
            + cfg.w_sep * sep
            + cfg.w_coh * coh
            + cfg.w_ali * ali
            + cfg.w_wall * virtual_agents(pos, vel, obstacles, cfg)
        )
        wanted = self._band_limited(wanted, pos, cfg)
        wanted[:2] = _limit(wanted[:2], cfg.speed_max_mps)
        wanted[2] = min(max(wanted[2], -cfg.speed_max_mps), cfg.speed_max_mps)
        self._cmd = self._cmd + _limit(wanted - self._cmd, cfg.accel_max_mps2 * max(dt_s, 0.0))
        self._yaw = self._heading(formation, pos, ref_pos, vel, members)
        return FlockOutput(
            FLOCKING, self._cmd.copy(), None, self._yaw, np.array(ref_pos, dtype=float),
            target, offset_error, heard, stale, nearest, age,
        )  # fmt: skip

    @staticmethod
    def _band_limited(v: np.ndarray, pos: np.ndarray, cfg: FlockConfig) -> np.ndarray:
        """No sinking below the band or climbing above it (NED: +z is down); outside it the
        vertical command points back in, FLK_GOAL_GAIN per metre."""
        out = np.array(v, dtype=float)
        alt = -pos[2]
        if alt <= cfg.alt_min_m:
            out[2] = min(out[2], -cfg.goal_gain * (cfg.alt_min_m - alt))
        elif alt >= cfg.alt_max_m:
            out[2] = max(out[2], cfg.goal_gain * (alt - cfg.alt_max_m))
        return out

    def _heading(
        self,
        formation: FlockOffset | None,
        pos: np.ndarray,
        ref_pos: np.ndarray,
        vel: np.ndarray,
        members: Sequence[NeighborBelief],
    ) -> float:
        policy = FlockYawPolicy.HOLD if formation is None else formation.yaw_policy
        if formation is not None and policy is FlockYawPolicy.FIXED:
            return formation.yaw_rad
        if policy is FlockYawPolicy.VELOCITY:
            mean = np.mean([vel, *[m.vel_ned_mps for m in members]], axis=0)
            if math.hypot(mean[0], mean[1]) >= _STILL_MPS:
                return math.atan2(mean[1], mean[0])
            return self._yaw
        if policy is FlockYawPolicy.REFERENCE:
            d = ref_pos - pos
            if math.hypot(d[0], d[1]) >= 0.5:
                return math.atan2(d[1], d[0])
            return self._yaw
        return self._yaw_entry
