"""Separation: the one safety core that keeps every vehicle clear of its neighbours, in every mode.

Each control step the setpoint a mode produced is shaped before the controller sees it, so that
no neighbour comes closer than the hard keep-out distance whatever the mode, its gains or its
commands ask (FLOCK's own rules included). The method is the buffered Voronoi cell of Zhou et al.
(RA-L 2017), as Crazyswarm2's onboard collision avoidance uses it, with three additions for a link
that can be late or lossy:

- the margin: a neighbour j must stay at least
      D_j = SEP_KEEPOUT + SEP_TRACK_M + closing_speed * (data age + SEP_REACT_T)
            + uncertainty(age)
  away (uncertainty: neighbor_belief.py), so a fast approach on old data keeps a wider berth;
  SEP_TRACK_M is room for the controller's tracking error and the estimate's (the cell bounds
  the setpoint, the keep-out is judged on where the vehicles really are);
- the cell: my goal point x must satisfy n_j . x >= n_j . p_j + b_j, n_j the unit vector from
  the neighbour's predicted position p_j to me. A fresh neighbour runs the same rule, so each
  takes half: b_j = (d_j + D_j) / 2 (the buffered Voronoi face; a vehicle already closer than
  D_j is pushed back out). A stale neighbour may be a lost vehicle: I take it all, and never
  move closer than I am: b_j = min(d_j, D_j);
- the goal: a position setpoint is the goal itself (its velocity feed-forward is scaled so that
  the goal plus SEP_HORIZON of it stays in the cell); a velocity setpoint's goal is where it
  leads in SEP_HORIZON; stick modes in which the pilot flies attitude are judged on the current
  velocity and, where SEP_STICK allows, overridden by a velocity setpoint (else only warned).
  The goal is projected onto the cell (halfspace.py); when the cell is empty the vehicle holds.

Two vehicles meeting head-on both step right (SEP_SIDESTEP) before their faces meet, as
Crazyflie's sidestep does, so a swap passes instead of stopping nose to nose. A vehicle blocked
by one neighbour and nearly still for SEP_DLOCK_T is in deadlock: the one with the higher system
id yields (its goal becomes a point clear of the other until its own goal is free again), the
other keeps its goal, and both say so in a STATUSTEXT. Before a move starts, `stale_obstruction`
tells the commander whether it heads towards a neighbour whose data is stale (the move is then
refused).

Pure: time as t_us and dt_s, arena NED, SI units.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.commander_api import Event, Severity
from autopilot.guidance.avoidance_status import SeparationStatus
from autopilot.guidance.halfspace import project
from autopilot.guidance.neighbor_belief import BeliefConfig, NeighborBelief, NeighborBeliefs
from autopilot.params import ParamGroup, ParamSpec
from autopilot.setpoint import Setpoint

# SEP_STICK: what avoidance does to a pilot flying a stick mode.
STICK_WARN = 0  # never override, only warn
STICK_OVERRIDE_ASSISTED = 1  # override POSCTL and ALTCTL; only warn in MANUAL and STABILIZED
STICK_OVERRIDE_ALL = 2

SEPARATION_PARAMS = ParamGroup(
    ParamSpec("SEP_ENABLE", 1.0, 0.0, 1.0, "enum", "Avoid neighbours in every mode: 0 off, 1 on"),
    ParamSpec("SEP_KEEPOUT", 1.0, 0.5, 3.0, "m", "Hard keep-out: least centre distance"),
    ParamSpec("SEP_TRACK_M", 0.1, 0.0, 0.5, "m", "Cell beyond keep-out for tracking error"),
    ParamSpec("SEP_REACT_T", 0.3, 0.0, 2.0, "s", "Margin per m/s of closing speed, plus age"),
    ParamSpec("SEP_HORIZON", 1.0, 0.2, 5.0, "s", "Velocity setpoints stay clear this long"),
    ParamSpec("SEP_STALE_T", 1.0, 0.1, 10.0, "s", "Neighbour data older than this is stale"),
    ParamSpec("SEP_FORGET_T", 30.0, 1.0, 600.0, "s", "Forget a neighbour not heard this long"),
    ParamSpec("SEP_NB_ACC", 2.0, 0.1, 10.0, "m/s2", "Neighbour accel for uncertainty growth"),
    ParamSpec("SEP_UNC_MAX", 1.0, 0.0, 5.0, "m", "Largest neighbour position uncertainty"),
    ParamSpec("SEP_DLOCK_T", 3.0, 0.5, 60.0, "s", "Blocked and still this long: deadlock"),
    ParamSpec("SEP_SIDESTEP", 0.5, 0.0, 3.0, "m", "Step right before a head-on neighbour"),
    ParamSpec("SEP_STICK", 1.0, 0.0, 2.0, "enum", "Sticks: 0 warn, 1 take POSCTL/ALTCTL, 2 all"),
)

STILL_MPS = 0.15  # slower than this a blocked vehicle counts as stuck
_CHANGED_M = 1e-3  # goal moved by more than this: the setpoint was shaped
_YIELD_CLEAR_M = 0.2  # a yielder's own goal is free again with this much room beyond D_j


@dataclass(frozen=True, slots=True)
class SeparationConfig:
    """SEPARATION_PARAMS in SI units."""

    enabled: bool
    keep_out_m: float
    tracking_m: float
    reaction_s: float
    horizon_s: float
    stale_s: float
    forget_s: float
    accel_bound_mps2: float
    uncertainty_max_m: float
    deadlock_s: float
    sidestep_m: float
    stick_policy: int

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> SeparationConfig:
        return cls(
            enabled=p["SEP_ENABLE"] >= 0.5,
            keep_out_m=p["SEP_KEEPOUT"],
            tracking_m=p["SEP_TRACK_M"],
            reaction_s=p["SEP_REACT_T"],
            horizon_s=p["SEP_HORIZON"],
            stale_s=p["SEP_STALE_T"],
            forget_s=p["SEP_FORGET_T"],
            accel_bound_mps2=p["SEP_NB_ACC"],
            uncertainty_max_m=p["SEP_UNC_MAX"],
            deadlock_s=p["SEP_DLOCK_T"],
            sidestep_m=p["SEP_SIDESTEP"],
            stick_policy=round(p["SEP_STICK"]),
        )

    @property
    def least_m(self) -> float:
        """The least distance the cell keeps: the keep-out, plus room for what the controller
        and the estimate miss (the cell bounds setpoints; the keep-out is judged on the truth)."""
        return self.keep_out_m + self.tracking_m

    @property
    def belief(self) -> BeliefConfig:
        return BeliefConfig(self.stale_s, self.accel_bound_mps2, self.uncertainty_max_m)


def overrides_pilot(policy: int, attitude_mode: bool) -> bool:
    """Whether avoidance may take over from a pilot: attitude_mode is MANUAL or STABILIZED (the
    sticks fly attitude and collective), else POSCTL / ALTCTL."""
    return policy >= STICK_OVERRIDE_ALL or (policy == STICK_OVERRIDE_ASSISTED and not attitude_mode)


def required_distance_m(
    least_m: float,
    closing_mps: np.ndarray | float,
    age_s: np.ndarray | float,
    reaction_s: float,
    uncertainty_m: np.ndarray | float,
) -> np.ndarray:
    """D_j for each neighbour: the cell's least distance (keep-out + tracking room), growing
    with closing speed times (data age + reaction time) and with the neighbour's position
    uncertainty."""
    closing = np.maximum(closing_mps, 0.0)
    return np.asarray(least_m + closing * (np.maximum(age_s, 0.0) + reaction_s) + uncertainty_m)


@dataclass(frozen=True, slots=True)
class Clearance:
    """One neighbour's face of my cell: n . x >= offset (normal: unit, from it to me)."""

    sysid: int
    distance_m: float
    required_m: float
    closing_mps: float
    normal: np.ndarray
    offset: float
    stale: bool


def _away(own_sysid: int, other_sysid: int) -> np.ndarray:
    """A direction to part two vehicles at the same point: opposite for the two, north/south."""
    return np.array([1.0 if own_sysid < other_sysid else -1.0, 0.0, 0.0])


def clearances(
    own_sysid: int,
    pos_ned_m: np.ndarray,
    vel_ned_mps: np.ndarray,
    neighbors: Sequence[NeighborBelief],
    cfg: SeparationConfig,
) -> list[Clearance]:
    """The faces of my buffered cell, one per neighbour (module doc), computed for all
    neighbours at once."""
    if not neighbors:
        return []
    nbs = NeighborBeliefs.of(neighbors)
    others = nbs.pos_ned_m
    others_vel = nbs.vel_ned_mps
    v_own = np.where(np.isfinite(vel_ned_mps), vel_ned_mps, 0.0)
    rel = pos_ned_m - others
    dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    normals = rel / np.maximum(dist, 1e-6)[:, None]
    for k in np.flatnonzero(dist <= 1e-6).tolist():
        normals[k] = _away(own_sysid, int(nbs.sysid[k]))
    closing = np.maximum(0.0, -np.einsum("ij,ij->i", normals, v_own - others_vel))
    age, unc, stale = nbs.age_s, nbs.uncertainty_m, nbs.stale
    need = required_distance_m(cfg.least_m, closing, age, cfg.reaction_s, unc)
    b = np.where(stale, np.minimum(dist, need), 0.5 * (dist + need))
    offsets = np.einsum("ij,ij->i", normals, others) + b
    return [
        Clearance(sysid, d, r, c, n, o, st)
        for sysid, d, r, c, n, o, st in zip(
            nbs.sysid.tolist(),
            dist.tolist(),
            need.tolist(),
            closing.tolist(),
            normals,
            offsets.tolist(),
            stale.tolist(),
            strict=True,
        )
    ]


def _ray_fraction(start: np.ndarray, step: np.ndarray, faces: Sequence[Clearance]) -> float:
    """How much of `step` from `start` stays in the cell (1.0: all of it); start must be in it."""
    s = 1.0
    for f in faces:
        rate = float(f.normal @ step)
        if rate < 0.0:
            room = float(f.normal @ start) - f.offset
            s = min(s, max(room, 0.0) / -rate)
    return s


def _first_face_hit(
    start: np.ndarray, step: np.ndarray, faces: Sequence[Clearance]
) -> tuple[float, Clearance | None]:
    """Along start + s * step (s >= 0): the first face met, and s there (inf: none)."""
    best, hit = math.inf, None
    for f in faces:
        rate = float(f.normal @ step)
        if rate < 0.0:
            s = max(float(f.normal @ start) - f.offset, 0.0) / -rate
            if s < best:
                best, hit = s, f
    return best, hit


def right_of(direction: np.ndarray) -> np.ndarray:
    """The horizontal unit vector to the right of a direction (NED: north -> east), zero when
    the direction has no horizontal part."""
    n, e = float(direction[0]), float(direction[1])
    h = math.hypot(n, e)
    return np.zeros(3) if h < 1e-9 else np.array([-e / h, n / h, 0.0])


def _all_far(
    pos: np.ndarray,
    vel: np.ndarray,
    goal_rel: np.ndarray,
    sp: Setpoint,
    neighbors: Sequence[NeighborBelief],
    cfg: SeparationConfig,
) -> tuple[int, float] | None:
    """(sysid, distance) of the nearest neighbour when every face of the cell is surely out of
    the goal's reach (None otherwise): a face is at least (d - D) / 2 from me, and D is at most
    the keep-out plus the uncertainty plus both speeds times (age + reaction)."""
    nbs = NeighborBeliefs.of(neighbors)
    rel = nbs.pos_ned_m - pos
    dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
    # Summed in the order of v @ v (einsum's order differs in the last bit)
    v = nbs.vel_ned_mps
    speeds = np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2])
    age, unc = nbs.age_s, nbs.uncertainty_m
    own_speed = math.sqrt(float(vel @ vel))
    need = cfg.least_m + (own_speed + speeds) * (age + cfg.reaction_s) + unc
    ff = sp.vel_ned_mps if sp.vel_ned_mps is not None else np.zeros(3)
    ff = np.where(np.isfinite(ff), ff, 0.0)
    reach = (
        math.sqrt(float(goal_rel @ goal_rel))
        + math.sqrt(float(ff @ ff)) * cfg.horizon_s
        + cfg.sidestep_m
    )
    if np.all(0.5 * (dist - need) > reach):
        k = int(np.argmin(dist))
        return int(nbs.sysid[k]), float(dist[k])
    return None


def _in_the_way(
    pos: np.ndarray, target: np.ndarray, face: Clearance, neighbors: Sequence[NeighborBelief]
) -> bool:
    """The neighbour of this face stands on the way from pos to the target: within its
    required distance (plus a little room) of that segment, the target included."""
    other = next(n for n in neighbors if n.sysid == face.sysid).pos_ned_m
    sx, sy, sz = (float(v) for v in target - pos)
    ox, oy, oz = (float(v) for v in other - pos)
    length2 = sx * sx + sy * sy + sz * sz
    s = 0.0 if length2 < 1e-12 else min(max((sx * ox + sy * oy + sz * oz) / length2, 0.0), 1.0)
    gap = math.sqrt((s * sx - ox) ** 2 + (s * sy - oy) ** 2 + (s * sz - oz) ** 2)
    return gap < face.required_m + _YIELD_CLEAR_M


def _holds(target: np.ndarray, face: Clearance, neighbors: Sequence[NeighborBelief]) -> bool:
    """The neighbour of this face is where we are going (target within its required distance
    plus a little room): stepping round it would circle it for ever."""
    return _in_the_way(target, target, face, neighbors)


def _sidestep(
    pos: np.ndarray,
    goal: np.ndarray,
    faces: Sequence[Clearance],
    cfg: SeparationConfig,
    position_goal: bool,
    taken: set[int],
) -> np.ndarray:
    """The goal moved to the right when the way to it meets a neighbour's face within
    SEP_SIDESTEP and that neighbour is ahead (both vehicles of a head-on pair do this, so they
    pass left side to left side). A position goal inside the cell is left alone: it is where the
    vehicle stops, the face beyond it is no obstacle. Nor is a neighbour that holds the place we
    are going to (`taken`): stepping round it would circle it for ever; that is a deadlock."""
    step = goal - pos
    step_len = float(np.linalg.norm(step))
    hit_s, hit = _first_face_hit(pos, step, faces)
    if hit is None or cfg.sidestep_m <= 0.0 or (position_goal and hit_s >= 1.0):
        return goal
    if hit.sysid in taken:
        return goal
    wall_m = hit_s * step_len
    head_on = float(hit.normal @ step) < -0.5 * step_len
    if not head_on or wall_m > cfg.sidestep_m:
        return goal
    return goal + right_of(step) * cfg.sidestep_m * (1.0 - wall_m / cfg.sidestep_m) ** 2


def stale_obstruction(
    pos_ned_m: np.ndarray,
    target_ned_m: np.ndarray,
    neighbors: Sequence[NeighborBelief],
    cfg: SeparationConfig,
) -> NeighborBelief | None:
    """A stale neighbour that a straight move from pos to target heads towards and would pass
    within its required distance (keep-out plus uncertainty) of; None when the move is clear."""
    if not cfg.enabled:
        return None
    pos = np.asarray(pos_ned_m, dtype=float)
    step = np.asarray(target_ned_m, dtype=float) - pos
    length2 = float(step @ step)
    if not np.all(np.isfinite(step)) or length2 < 1e-12:
        return None
    for nb in neighbors:
        if not nb.stale:
            continue
        to_nb = nb.pos_ned_m - pos
        if float(step @ to_nb) <= 0.0:
            continue  # moving away from it
        s = min(max(float(step @ to_nb) / length2, 0.0), 1.0)
        closest = float(np.linalg.norm(pos + s * step - nb.pos_ned_m))
        if closest < cfg.least_m + nb.uncertainty_m:
            return nb
    return None


def _axis_kinds(sp: Setpoint) -> tuple[str, str, str]:
    """Per axis how the setpoint flies it: 'p' position, 'v' velocity, 'a' attitude/thrust."""
    kinds = []
    for i in range(3):
        pos = math.nan if sp.pos_ned_m is None else float(sp.pos_ned_m[i])
        vel = math.nan if sp.vel_ned_mps is None else float(sp.vel_ned_mps[i])
        kinds.append("p" if math.isfinite(pos) else "v" if math.isfinite(vel) else "a")
    return kinds[0], kinds[1], kinds[2]


class SeparationFilter:
    """The setpoint shaping of one vehicle (module doc). `shape()` once per control step."""

    def __init__(self, own_sysid: int) -> None:
        self.own_sysid = own_sysid
        self._events: list[Event] = []
        self._status = SeparationStatus()
        self._stuck_s = 0.0
        self._stuck_with = 0
        self._yield_to = 0
        self._yield_dir: np.ndarray | None = None  # unit, from the vehicle yielded to
        self._yield_parked_s = 0.0  # how long the vehicle yielded to has been still
        self._deadlock_with = 0
        self._boxed = False
        self._warned: set[int] = set()
        self._hold_ned_m: np.ndarray | None = None  # last goal known to be in the cell
        self._shaped_s = 0.0

    @property
    def status(self) -> SeparationStatus:
        return self._status

    def take_events(self) -> list[Event]:
        out, self._events = self._events, []
        return out

    def reset(self) -> None:
        """A new command or mode: forget deadlock and yielding (the old goal is gone)."""
        self._stuck_s, self._stuck_with = 0.0, 0
        self._end_yield()

    def _end_yield(self) -> None:
        self._yield_to = self._deadlock_with = 0
        self._yield_dir = None
        self._yield_parked_s = 0.0

    def _say(self, t_us: int, severity: Severity, text: str) -> None:
        self._events.append(Event(int(t_us), severity, text[:50]))

    def shape(
        self,
        t_us: int,
        dt_s: float,
        pos_ned_m: np.ndarray,
        vel_ned_mps: np.ndarray,
        setpoint: Setpoint,
        neighbors: Sequence[NeighborBelief],
        cfg: SeparationConfig,
        pilot_override: bool | None = None,
        target_ned_m: np.ndarray | None = None,
    ) -> Setpoint:
        """The setpoint to fly. pilot_override: None for auto modes (always shaped); for stick
        modes whether avoidance may take over (overrides_pilot) or only warn. target_ned_m: where
        the mode is going in the end (a go-to's point, a waypoint, home), when it has one: a
        neighbour there holds our place (no sidestep; a deadlock decides), and a yield ends when
        it is free."""
        pos = np.asarray(pos_ned_m, dtype=float)
        vel = np.asarray(vel_ned_mps, dtype=float)
        flying = not setpoint.idle and bool(np.all(np.isfinite(pos)))
        if not cfg.enabled or not flying or not neighbors:
            self._status = SeparationStatus(shaped_s=self._shaped_s)
            self._stuck_s, self._hold_ned_m = 0.0, None
            return setpoint
        horizon = cfg.horizon_s
        kinds = _axis_kinds(setpoint)
        v_now = np.where(np.isfinite(vel), vel, 0.0)
        goal_rel = np.empty(3)
        for i, kind in enumerate(kinds):
            if kind == "p":
                assert setpoint.pos_ned_m is not None
                goal_rel[i] = float(setpoint.pos_ned_m[i]) - pos[i]
            elif kind == "v":
                assert setpoint.vel_ned_mps is not None
                goal_rel[i] = float(setpoint.vel_ned_mps[i]) * horizon
            else:
                goal_rel[i] = v_now[i] * horizon
        if not (self._yield_to or self._boxed or self._stuck_with or self._warned):
            far = _all_far(pos, v_now, goal_rel, setpoint, neighbors, cfg)
            if far is not None:
                # No face within reach of the goal: nothing to shape (the usual case, cheap).
                self._status = SeparationStatus(
                    nearest_sysid=far[0], nearest_m=far[1], shaped_s=self._shaped_s
                )
                self._hold_ned_m = None
                return setpoint
        faces = clearances(self.own_sysid, pos, vel, neighbors, cfg)
        nearest = min(faces, key=lambda f: f.distance_m)
        by_id = {f.sysid: f for f in faces}
        own_goal = pos + goal_rel
        target = own_goal if target_ned_m is None else np.asarray(target_ned_m, dtype=float)
        taken = {f.sysid for f in faces if _holds(target, f, neighbors)}

        goal = own_goal
        yield_face = by_id.get(self._yield_to)
        if yield_face is not None:
            other = next(n for n in neighbors if n.sysid == self._yield_to)
            parked = float(np.linalg.norm(other.vel_ned_mps)) < STILL_MPS
            self._yield_parked_s = self._yield_parked_s + dt_s if parked else 0.0
            # Over when the other has gone by, or has parked somewhere not ours: it is an
            # obstacle then, and the cell steers round it (waiting would be for ever).
            done = (self._yield_parked_s >= cfg.deadlock_s) and not _holds(
                target, yield_face, neighbors
            )
            if done or not _in_the_way(pos, target, yield_face, neighbors):
                self._say(t_us, Severity.INFO, f"Yield to {self._yield_to} over")
                self._end_yield()
            else:
                goal = self._yield_goal(pos, yield_face, cfg)
        elif self._yield_to:
            self._end_yield()  # the other vehicle is gone

        goal = _sidestep(
            pos, goal, faces, cfg, kinds[0] == "p", taken if target_ned_m is not None else set()
        )
        proj = project(
            goal, np.array([f.normal for f in faces]), np.array([f.offset for f in faces])
        )
        if not proj.feasible:
            if not self._boxed:
                self._say(t_us, Severity.WARNING, "Separation: boxed in, holding")
            self._boxed = True
            hold = self._hold_ned_m if self._hold_ned_m is not None else pos
            out = self._replace(setpoint, kinds, pos, hold, horizon, pilot_override)
            self._finish(t_us, dt_s, vel, faces, nearest, 0, out is not setpoint, cfg)
            return out
        self._boxed = False
        shaped = float(np.linalg.norm(proj.point - own_goal)) > _CHANGED_M
        blocker = 0
        if proj.active:
            k = int(np.argmax(proj.multipliers))
            blocker = faces[proj.active[k]].sysid
        if shaped:
            out = self._replace(setpoint, kinds, pos, proj.point, horizon, pilot_override)
        else:
            out = self._scaled_feed_forward(setpoint, kinds, proj.point, faces, horizon)
        self._hold_ned_m = proj.point if kinds[0] == "p" else pos
        if shaped and pilot_override is False:
            self._warn(t_us, by_id[blocker] if blocker else nearest)
        elif not shaped:
            self._warned.clear()
        self._finish(
            t_us, dt_s, vel, faces, nearest, blocker if shaped else 0, out is not setpoint, cfg
        )
        return out

    # ---------------------------------------------------------------- goal shaping
    def _replace(
        self,
        sp: Setpoint,
        kinds: tuple[str, str, str],
        pos: np.ndarray,
        goal: np.ndarray,
        horizon: float,
        pilot_override: bool | None,
    ) -> Setpoint:
        """sp with its goal moved to `goal`: position axes to the point (feed-forward dropped),
        velocity axes to the velocity reaching it in the horizon, pilot axes likewise when
        allowed (else sp unchanged)."""
        if pilot_override is False:
            return sp
        new_pos = None if sp.pos_ned_m is None else np.array(sp.pos_ned_m, dtype=float)
        new_vel = np.full(3, math.nan) if sp.vel_ned_mps is None else np.array(sp.vel_ned_mps)
        new_acc = None if sp.accel_ned_mps2 is None else np.array(sp.accel_ned_mps2, dtype=float)
        roll, pitch, thrust = sp.roll_rad, sp.pitch_rad, sp.thrust_frac
        for i, kind in enumerate(kinds):
            if kind == "p":
                assert new_pos is not None
                new_pos[i] = goal[i]
                new_vel[i] = 0.0  # the old feed-forward led out of the cell
            else:
                new_vel[i] = (goal[i] - pos[i]) / horizon
            if new_acc is not None:
                new_acc[i] = 0.0
        if kinds[0] == "a" or kinds[1] == "a":
            roll = pitch = None  # the horizontal axes now fly the velocity
        if kinds[2] == "a":
            thrust = None
        return dataclasses.replace(
            sp,
            pos_ned_m=new_pos,
            vel_ned_mps=new_vel,
            accel_ned_mps2=new_acc,
            roll_rad=roll,
            pitch_rad=pitch,
            thrust_frac=thrust,
        )

    @staticmethod
    def _scaled_feed_forward(
        sp: Setpoint,
        kinds: tuple[str, str, str],
        goal: np.ndarray,
        faces: Sequence[Clearance],
        horizon: float,
    ) -> Setpoint:
        """A position goal inside the cell keeps its point; its velocity feed-forward is scaled
        so that the point plus a horizon of it stays inside (Crazyflie's trajectory rule)."""
        if kinds != ("p", "p", "p") or sp.vel_ned_mps is None:
            return sp
        ff = np.where(np.isfinite(sp.vel_ned_mps), sp.vel_ned_mps, 0.0)
        s = _ray_fraction(goal, ff * horizon, faces)
        if s >= 1.0:
            return sp
        return dataclasses.replace(sp, vel_ned_mps=np.asarray(sp.vel_ned_mps) * s)

    def _yield_goal(self, pos: np.ndarray, face: Clearance, cfg: SeparationConfig) -> np.ndarray:
        """Where a yielding vehicle waits: clear of the other by its required distance plus a
        sidestep, in the direction (from the other) fixed when the deadlock began: back along
        the line between them and a little to the right of it."""
        other_pos = pos - face.normal * face.distance_m
        if self._yield_dir is None:
            side = right_of(-face.normal) * cfg.sidestep_m
            away = face.normal * (face.required_m + cfg.sidestep_m) + side
            self._yield_dir = away / float(np.linalg.norm(away))
        return other_pos + self._yield_dir * (face.required_m + cfg.sidestep_m)

    # ---------------------------------------------------------------- bookkeeping
    def _warn(self, t_us: int, face: Clearance) -> None:
        if face.sysid not in self._warned:
            self._warned.add(face.sysid)
            self._say(t_us, Severity.WARNING, f"Proximity: {face.sysid} at {face.distance_m:.1f} m")

    def _finish(
        self,
        t_us: int,
        dt_s: float,
        vel: np.ndarray,
        faces: Sequence[Clearance],
        nearest: Clearance,
        blocker: int,
        changed: bool,
        cfg: SeparationConfig,
    ) -> None:
        """Deadlock timing and the status. blocker: the neighbour limiting a shaped goal (0: the
        goal was not shaped, or the cell was empty)."""
        speed = float(np.linalg.norm(np.where(np.isfinite(vel), vel, 0.0)))
        if changed:
            self._shaped_s += dt_s
        if self._yield_to:
            pass  # yielding: the deadlock holds until the yield is over
        elif blocker and speed < STILL_MPS:
            self._stuck_s = self._stuck_s + dt_s if blocker == self._stuck_with else 0.0
            self._stuck_with = blocker
            if blocker != self._deadlock_with:
                self._deadlock_with = 0  # stuck on another one now: a new deadlock to decide
        else:
            self._stuck_s, self._stuck_with = 0.0, 0
            if not blocker:
                self._deadlock_with = 0
        face = next((f for f in faces if f.sysid == self._stuck_with), None)
        if face is not None and self._stuck_s >= cfg.deadlock_s and not self._deadlock_with:
            self._deadlock_with = face.sysid
            if face.stale:
                self._say(t_us, Severity.WARNING, f"Blocked by {face.sysid} (stale): holding")
            elif self.own_sysid > face.sysid:
                self._yield_to = face.sysid
                self._say(t_us, Severity.WARNING, f"Deadlock with {face.sysid}: yielding")
            else:
                self._say(t_us, Severity.WARNING, f"Deadlock with {face.sysid}: holding")
        self._status = SeparationStatus(
            nearest_sysid=nearest.sysid,
            nearest_m=nearest.distance_m,
            shaped=changed,
            blocked_by=blocker,
            yielding_to=self._yield_to,
            deadlock_with=self._deadlock_with,
            boxed_in=self._boxed,
            stale=sum(1 for f in faces if f.stale),
            shaped_s=self._shaped_s,
        )
