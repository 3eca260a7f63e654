"""Regression criteria: pure judgements of what was flown (the SITL truth log) against what the
pilot asked for (FlightRecord), in SI units on simulated time.

    [[criterion]]
    kind = "hold_error"      # max distance from the hold point over a window
    window = "hold"
    alt_m = 1.5              # the point: alt_m above where the vehicle rested at the start
    max_m = 0.1

Kinds: hold_error, waypoints_passed (max_m per waypoint), velocity_rms (max_mps, settle_s),
landed_disarmed, no_crash, inside_arena (margin_m; radius_m for a field other than the arena),
min_separation (min_m), statustext (window or at_s, contains, within_s), mode_reached (window or
at_s, mode, within_s), motors_off (window or at_s, within_s), offset_error (window, max_m, settle_s:
distance from the flock reference plus the offset the pilot commanded), mission_time (max_s: mission
start to last item reached), task_waypoints and task_fitness (a `task` step's episode scored on
truth by design.tasks, the one home of eq. 1 and eq. 2: task_waypoints min_visited, max_m: the
chain's first min_visited waypoints each passed within max_m, default the 0.305 m visit radius,
every waypoint's miss reported; task_fitness min (eq. 1, m/s) or max (eq. 2, m^2/s^2)). The timed
kinds report the reaction time from the window's start (or at_s).

A criterion may name its vehicles (vehicles = [3]; default: all). Flock kinds judge the whole
flock at once (reported as vehicle 0), with gcs.flock_metrics on the truth of every vehicle:
polarisation (window, min, speed_min_mps: the mean order parameter while the flock's centroid
moves at least that fast, default 0.2 m/s), nearest_neighbor (window, min_m, max_m: the mean
nearest-neighbour distance, the lattice's spacing), connected (window, radius_m, max: connected
components), collisions (rotor discs touching, centre distance under two disc radii of
sitl/crash.py), time_outside (margin_m, max_s: time any vehicle was outside the arena),
flock_separation (window or the whole
run, min_m: the least distance between any two).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs import flock_metrics as fm
from sitl.crash import ROTOR_RADIUS_M
from sitl.scenario import ARENA_HEIGHT_M, ARENA_RADIUS_M
from ultraswarm.pilot import FlightRecord, TaskFlight

Truth = dict[str, np.ndarray]


@dataclass(frozen=True)
class Verdict:
    sysid: int
    kind: str
    passed: bool
    figure: float  # the measured number (NaN where there is none)
    bound: float
    unit: str
    detail: str = ""

    def line(self) -> str:
        mark = "PASS" if self.passed else "FAIL"
        fig = "" if math.isnan(self.figure) else f" {self.figure:.3f} {self.unit}"
        bound = "" if math.isnan(self.bound) else f" (bound {self.bound:g} {self.unit})"
        return f"{mark} vehicle {self.sysid} {self.kind}:{fig}{bound} {self.detail}".rstrip()


def _t_s(run: Truth) -> np.ndarray:
    return run["t_us"] / 1e6


def _pos(run: Truth) -> np.ndarray:
    return np.column_stack([run["n"], run["e"], run["d"]])


def _vel(run: Truth) -> np.ndarray:
    return np.column_stack([run["vn"], run["ve"], run["vd"]])


def _in(run: Truth, start_s: float, end_s: float) -> np.ndarray:
    t = _t_s(run)
    return (t >= start_s) & (t <= end_s)


def _body_to_ned(run: Truth, idx: np.ndarray, v_body: np.ndarray) -> np.ndarray:
    """A body-frame (BODY_NED: forward, right, down in the yaw-rotated frame) velocity in NED."""
    qw, qx, qy, qz = run["qw"][idx], run["qx"][idx], run["qy"][idx], run["qz"][idx]
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack(
        [c * v_body[0] - s * v_body[1], s * v_body[0] + c * v_body[1], np.full_like(c, v_body[2])]
    )


@dataclass(frozen=True)
class Flown:
    """One vehicle's flight as the criteria see it: its truth, every vehicle's truth, what the
    pilot asked for, and the world's events."""

    sysid: int
    run: Truth
    runs: dict[int, Truth]
    record: FlightRecord
    events: list[dict[str, Any]]


def judge(crit: dict[str, Any], flown: Flown) -> Verdict:
    kind = str(crit["kind"])
    fn = _JUDGES.get(kind) or _FLOCK_JUDGES.get(kind)
    if fn is None:
        known = ", ".join([*_JUDGES, *_FLOCK_JUDGES])
        raise ValueError(f"unknown criterion kind {kind!r}; known: {known}")
    return fn(crit, flown)


def is_flock_kind(crit: dict[str, Any]) -> bool:
    """A criterion on the whole flock: judged once, as vehicle 0."""
    return str(crit["kind"]) in _FLOCK_JUDGES


@dataclass(frozen=True)
class Stacked:
    """Every vehicle's truth on the instants they share: t_s (T,), ids (N,), pos and vel
    (T, N, 3)."""

    t_s: np.ndarray
    ids: list[int]
    pos: np.ndarray
    vel: np.ndarray

    def during(self, start_s: float, end_s: float) -> Stacked:
        k = (self.t_s >= start_s) & (self.t_s <= end_s)
        return Stacked(self.t_s[k], self.ids, self.pos[k], self.vel[k])


def stack(runs: dict[int, Truth]) -> Stacked:
    ids = sorted(runs)
    if not ids:
        return Stacked(np.zeros(0), [], np.zeros((0, 0, 3)), np.zeros((0, 0, 3)))
    common = runs[ids[0]]["t_us"]
    for i in ids[1:]:
        common = np.intersect1d(common, runs[i]["t_us"])
    rows = [np.searchsorted(runs[i]["t_us"], common) for i in ids]
    pos = np.stack([_pos(runs[i])[r] for i, r in zip(ids, rows, strict=True)], axis=1)
    vel = np.stack([_vel(runs[i])[r] for i, r in zip(ids, rows, strict=True)], axis=1)
    return Stacked(common / 1e6, ids, pos, vel)


def _flock_window(crit: dict[str, Any], f: Flown) -> Stacked:
    """The flock's truth in the criterion's window (the first vehicle's marks), or all of it."""
    st = stack(f.runs)
    if "window" not in crit or not f.runs:  # nothing flown (the run's error says why)
        return st
    w = f.record.window(min(f.runs), crit["window"])
    return st.during(w.start_s, w.end_s)


def _hold_error(crit: dict[str, Any], f: Flown) -> Verdict:
    w = f.record.window(f.sysid, crit["window"])
    home = _pos(f.run)[0]  # resting on its skids before take-off: what the vehicle calls home
    point = home - np.array([0.0, 0.0, float(crit["alt_m"])])
    idx = _in(f.run, w.start_s, w.end_s)
    err = np.linalg.norm(_pos(f.run)[idx] - point, axis=1)
    return _largest_error(
        f.sysid, "hold_error", err, float(crit["max_m"]), f"over {w.end_s - w.start_s:.1f} s"
    )


def _largest_error(sysid: int, kind: str, err: np.ndarray, bound_m: float, where: str) -> Verdict:
    """A verdict on the largest of some distance errors (m), with their rms beside it."""
    figure = float(err.max()) if err.size else math.nan
    rms = float(np.sqrt((err**2).mean())) if err.size else math.nan
    return Verdict(
        sysid, kind, err.size > 0 and figure <= bound_m, figure, bound_m, "m",
        f"rms {rms:.3f} m {where}",
    )  # fmt: skip


def _waypoints_passed(crit: dict[str, Any], f: Flown) -> Verdict:
    points = np.array(f.record.waypoints[f.sysid])
    pos = _pos(f.run)
    misses = [float(np.linalg.norm(pos - p, axis=1).min()) for p in points]
    bound = float(crit.get("max_m", 0.305))
    worst = max(misses) if misses else math.nan
    return Verdict(
        f.sysid,
        "waypoints_passed",
        bool(misses) and worst <= bound,
        worst,
        bound,
        "m",
        "misses " + ", ".join(f"{m:.3f}" for m in misses),
    )


def _velocity_rms(crit: dict[str, Any], f: Flown) -> Verdict:
    settle = float(crit.get("settle_s", 0.0))
    errs = []
    for start, end, v_cmd, frame in f.record.velocity_cmds[f.sysid]:
        idx = np.nonzero(_in(f.run, start + settle, end))[0]
        if idx.size == 0:
            continue
        cmd = np.asarray(v_cmd, dtype=float)
        target = _body_to_ned(f.run, idx, cmd) if frame == "body" else np.tile(cmd, (idx.size, 1))
        errs.append(np.linalg.norm(_vel(f.run)[idx] - target, axis=1))
    e = np.concatenate(errs) if errs else np.array([])
    rms = float(np.sqrt((e**2).mean())) if e.size else math.nan
    bound = float(crit["max_mps"])
    return Verdict(
        f.sysid,
        "velocity_rms",
        e.size > 0 and rms <= bound,
        rms,
        bound,
        "m/s",
        f"{len(errs)} segments, settle {settle:g} s excluded",
    )


def _landed_disarmed(_crit: dict[str, Any], f: Flown) -> Verdict:
    ok = bool(f.run["on_ground"][-1] == 1.0 and f.run["armed"][-1] == 0.0)
    return Verdict(
        f.sysid,
        "landed_disarmed",
        ok,
        math.nan,
        math.nan,
        "",
        f"on_ground {bool(f.run['on_ground'][-1])}, armed {bool(f.run['armed'][-1])}",
    )


def _no_crash(_crit: dict[str, Any], f: Flown) -> Verdict:
    crashes = [e for e in f.events if e.get("event") == "crash" and e.get("sysid") == f.sysid]
    detail = "; ".join(f"{e['kind']} at {e['t_us'] / 1e6:.2f} s: {e['detail']}" for e in crashes)
    return Verdict(f.sysid, "no_crash", not crashes, float(len(crashes)), 0.0, "crashes", detail)


def _inside_arena(crit: dict[str, Any], f: Flown) -> Verdict:
    r = np.hypot(f.run["n"], f.run["e"])
    bound = float(crit.get("radius_m", ARENA_RADIUS_M)) - float(crit.get("margin_m", 0.0))
    return Verdict(
        f.sysid,
        "inside_arena",
        float(r.max()) <= bound,
        float(r.max()),
        bound,
        "m",
        "largest distance from the arena centre",
    )


def _min_separation(crit: dict[str, Any], f: Flown) -> Verdict:
    t_us = f.run["t_us"]
    worst, other = math.inf, 0
    for j, other_run in f.runs.items():
        if j == f.sysid:
            continue
        common, ia, ib = np.intersect1d(t_us, other_run["t_us"], return_indices=True)
        if common.size:
            d = np.linalg.norm(_pos(f.run)[ia] - _pos(other_run)[ib], axis=1)
            if d.min() < worst:
                worst, other = float(d.min()), j
    bound = float(crit["min_m"])
    return Verdict(
        f.sysid,
        "min_separation",
        worst >= bound,
        worst,
        bound,
        "m",
        f"closest to vehicle {other}" if other else "alone",
    )


def _reaction(crit: dict[str, Any], f: Flown, kind: str, times: list[float], what: str) -> Verdict:
    """The first of `times` at or after the trigger (a marked window's start, or a world event's
    sim time at_s), judged against within_s."""
    start = (
        float(crit["at_s"]) if "at_s" in crit else f.record.window(f.sysid, crit["window"]).start_s
    )
    within = float(crit.get("within_s", math.inf))
    first = min((t for t in times if t >= start), default=math.nan)
    return Verdict(
        f.sysid,
        kind,
        first - start <= within,
        first - start,
        within,
        "s",
        f"from the trigger to {what}",
    )


def _statustext(crit: dict[str, Any], f: Flown) -> Verdict:
    words = str(crit["contains"]).lower()
    times = [t for t, text in f.record.statustexts[f.sysid] if words in text.lower()]
    return _reaction(crit, f, f"statustext '{crit['contains']}'", times, "the text")


def _mode_reached(crit: dict[str, Any], f: Flown) -> Verdict:
    modes = {str(m) for m in (crit["mode"] if isinstance(crit["mode"], list) else [crit["mode"]])}
    times = [t for t, m in f.record.mode_changes[f.sysid] if m in modes]
    return _reaction(crit, f, f"mode {'/'.join(sorted(modes))}", times, "the mode")


def _motors_off(crit: dict[str, Any], f: Flown) -> Verdict:
    t = _t_s(f.run)
    off = (f.run["motor_upper"] == 0.0) & (f.run["motor_lower"] == 0.0)
    return _reaction(crit, f, "motors_off", [float(x) for x in t[off]], "both motors off")


def _offset_error(crit: dict[str, Any], f: Flown) -> Verdict:
    w = f.record.window(f.sysid, crit["window"])
    start = w.start_s + float(crit.get("settle_s", 0.0))
    commanded = [o for o in f.record.offsets.get(f.sysid, []) if o.t_s <= start]
    bound = float(crit["max_m"])
    if not commanded:
        return Verdict(f.sysid, "offset_error", False, math.nan, bound, "m", "no offset commanded")
    cmd = commanded[-1]
    st = stack(f.runs).during(start, w.end_s)
    offsets = []
    for i in st.ids:
        mine = [o for o in f.record.offsets.get(i, []) if o.t_s <= start]
        offsets.append(mine[-1].offset_ned_m if mine else (0.0, 0.0, 0.0))
    leader = st.ids.index(cmd.leader_sysid) if cmd.leader_sysid in st.ids else None
    err = fm.offset_errors(st.pos, np.array(offsets), leader)[:, st.ids.index(f.sysid)]
    ref = f"leader {cmd.leader_sysid}" if leader is not None else "centroid"
    offset = tuple(round(v, 2) for v in cmd.offset_ned_m)
    return _largest_error(f.sysid, "offset_error", err, bound, f"from the {ref} + {offset}")


def _mission_time(crit: dict[str, Any], f: Flown) -> Verdict:
    w = f.record.window(f.sysid, crit.get("window", "mission"))
    last = max((t for t, _seq in f.record.reached.get(f.sysid, []) if t >= w.start_s), default=None)
    figure = math.nan if last is None else last - w.start_s
    bound = float(crit.get("max_s", math.inf))
    return Verdict(
        f.sysid, "mission_time", figure <= bound, figure, bound, "s", "start to last item reached"
    )


@dataclass(frozen=True)
class TaskScore:
    """A task episode scored on truth: eq. 1 (m/s) or eq. 2 (m^2/s^2), the waypoints visited in
    order (design.tasks.Episode on truth), the chain and each waypoint's closest approach during
    the episode (m), and the episode's truth at the task's step: t_s, pos, vel and the commanded
    velocity."""

    flight: TaskFlight
    fitness: float
    visited: int
    waypoints_ned_m: np.ndarray  # (M, 3); (0, 3) for the velocity task
    misses_m: list[float]
    t_s: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    target: np.ndarray


def score_task(f: Flown, which: int = -1) -> TaskScore:
    """The vehicle's task episode `which` (default its last), replayed step by step on truth:
    the truth sample at or before each of the N control steps. Velocity task: the command at
    each step is the one the pilot was sending then (its record, on the vehicle's clock)."""
    from design.tasks import Episode, TaskConfig, TaskInstances, make_instances
    from flightcore.rotation import quat_to_euler

    flights = f.record.tasks.get(f.sysid) or []
    if not flights:
        raise KeyError(f"vehicle {f.sysid} flew no task")
    tf = flights[which]
    inst = make_instances(TaskConfig(tf.task, speed_scale=tf.speed_scale), tf.seed, tf.instances)
    cfg, k = inst.config, slice(tf.instance, tf.instance + 1)
    wps = None if inst.waypoints is None else inst.waypoints[k]
    t_s = tf.start_s + cfg.dt_s * np.arange(1, cfg.n_steps + 1)
    rows = np.clip(np.searchsorted(_t_s(f.run), t_s, side="right") - 1, 0, len(f.run["t_us"]) - 1)
    pos, vel = _pos(f.run)[rows], _vel(f.run)[rows]
    quat = np.column_stack([f.run[k][rows] for k in ("qw", "qx", "qy", "qz")])
    euler = quat_to_euler(quat)
    target = np.zeros_like(vel)
    for start, _end, v, frame in f.record.velocity_cmds.get(f.sysid, []):
        if frame == "ned" and tf.task == "velocity":
            # The command during step n (sent by its start; in order, the newest hold wins).
            target[t_s - cfg.dt_s >= start - 1e-6] = v
    # Velocity task: the schedule as the pilot commanded it, one row per step.
    commands = target[None] if tf.task == "velocity" else None
    ep = Episode(TaskInstances(cfg, inst.start_ned_m[k], inst.yaw_ref_rad[k], wps, commands), 1)
    for n in range(cfg.n_steps):
        ep.step(pos[n : n + 1], vel[n : n + 1], euler[n : n + 1])
    misses = []
    if wps is not None:
        misses = [float(np.linalg.norm(pos - w, axis=1).min()) for w in wps[0]]
    fitness = float(ep.fitness()[0])
    return TaskScore(
        tf,
        fitness if tf.task == "waypoint" else -fitness,
        int(ep.visited[0]),
        np.zeros((0, 3)) if wps is None else wps[0],
        misses,
        t_s,
        pos,
        vel,
        target,
    )


def _task_waypoints(crit: dict[str, Any], f: Flown) -> Verdict:
    sc = score_task(f)
    need = int(crit.get("min_visited", len(sc.misses_m)))
    bound = float(crit.get("max_m", 0.305))
    first = sc.misses_m[:need]
    ok = len(first) == need and all(m <= bound for m in first)
    return Verdict(
        f.sysid,
        "task_waypoints",
        ok,
        float(max(first)) if first else math.nan,
        bound,
        "m",
        f"{sc.flight.label or 'vehicle'}: worst miss of the first {need}; misses "
        + ", ".join(f"{m:.3f}" for m in sc.misses_m)
        + f"; visited in order {sc.visited} of {len(sc.misses_m)}; eq. 1 {sc.fitness:.3f} m/s",
    )


def _task_fitness(crit: dict[str, Any], f: Flown) -> Verdict:
    sc = score_task(f)
    who = sc.flight.label or "vehicle"
    if sc.flight.task == "waypoint":
        bound = float(crit["min"])
        return Verdict(
            f.sysid, "task_fitness", sc.fitness >= bound, sc.fitness, bound, "m/s",
            f"{who}: eq. 1 (at least the bound)",
        )  # fmt: skip
    bound = float(crit["max"])
    return Verdict(
        f.sysid, "task_fitness", sc.fitness <= bound, sc.fitness, bound, "m^2/s^2",
        f"{who}: eq. 2 (at most the bound)",
    )  # fmt: skip


def _polarisation(crit: dict[str, Any], f: Flown) -> Verdict:
    st = _flock_window(crit, f)
    # While migrating: the instants the flock as a whole moves (its centroid's speed); every
    # vehicle not hovering counts then.
    speed_min = float(crit.get("speed_min_mps", 0.2))
    moving = (
        np.linalg.norm(st.vel.mean(axis=1), axis=1) >= speed_min
        if st.vel.size
        else np.zeros(len(st.t_s), dtype=bool)
    )
    pol = fm.polarisation(st.vel[moving], 0.05)
    defined = pol[np.isfinite(pol)]
    bound = float(crit["min"])
    figure = float(defined.mean()) if defined.size else math.nan
    low = float(np.percentile(defined, 5)) if defined.size else math.nan
    share = defined.size / max(len(st.t_s), 1)
    return Verdict(
        0,
        "polarisation",
        defined.size > 0 and figure >= bound,
        figure,
        bound,
        "",
        f"mean while moving ({share:.0%} of the window); 5th percentile {low:.3f}",
    )


def _nearest_neighbor(crit: dict[str, Any], f: Flown) -> Verdict:
    st = _flock_window(crit, f)
    nn = fm.nearest_neighbor_distances(st.pos)
    figure = float(nn.mean()) if nn.size else math.nan
    lo, hi = float(crit.get("min_m", 0.0)), float(crit.get("max_m", math.inf))
    return Verdict(
        0,
        "nearest_neighbor",
        nn.size > 0 and lo <= figure <= hi,
        figure,
        lo,
        "m",
        f"mean nearest-neighbour distance, allowed {lo:g}..{hi:g} m; min {float(nn.min()):.3f}"
        if nn.size
        else "no samples",
    )


def _connected(crit: dict[str, Any], f: Flown) -> Verdict:
    st = _flock_window(crit, f)
    comps = fm.components_over_time(st.pos, float(crit.get("radius_m", 3.0)))
    bound = float(crit.get("max", 1))
    figure = float(comps.max()) if comps.size else math.nan
    share = float((comps > bound).mean()) if comps.size else math.nan
    return Verdict(
        0,
        "connected",
        comps.size > 0 and figure <= bound,
        figure,
        bound,
        "components",
        f"within {crit.get('radius_m', 3.0)} m; {share:.0%} of the time above the bound",
    )


def _collisions(crit: dict[str, Any], f: Flown) -> Verdict:
    st = stack(f.runs)
    pairs = fm.collision_pairs(st.pos, ROTOR_RADIUS_M) if st.pos.size else []
    names = ", ".join(f"{st.ids[i]}-{st.ids[j]}" for i, j in pairs)
    return Verdict(
        0,
        "collisions",
        not pairs,
        float(len(pairs)),
        0.0,
        "pairs",
        f"rotor discs touching ({2 * ROTOR_RADIUS_M:.3f} m): {names or 'none'}",
    )


def _time_outside(crit: dict[str, Any], f: Flown) -> Verdict:
    st = stack(f.runs)
    margin = float(crit.get("margin_m", 0.0))
    out = fm.outside_arena(st.pos, ARENA_RADIUS_M - margin, ARENA_HEIGHT_M - margin)
    dt = float(np.median(np.diff(st.t_s))) if len(st.t_s) > 1 else 0.0
    figure = float(out.any(axis=1).sum()) * dt
    bound = float(crit.get("max_s", 0.0))
    return Verdict(0, "time_outside", figure <= bound, figure, bound, "s", f"margin {margin:g} m")


def _flock_separation(crit: dict[str, Any], f: Flown) -> Verdict:
    st = _flock_window(crit, f)
    dmin = fm.min_pairwise_distance(st.pos) if st.pos.size else np.array([])
    figure = float(dmin.min()) if dmin.size else math.nan
    bound = float(crit["min_m"])
    where = ""
    if dmin.size:
        k = int(np.argmin(dmin))
        d = fm.pairwise_distances(st.pos[k])
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        where = f"vehicles {st.ids[i]}-{st.ids[j]} at {st.t_s[k]:.2f} s"
    return Verdict(0, "flock_separation", figure >= bound, figure, bound, "m", where)


_FLOCK_JUDGES = {
    "polarisation": _polarisation,
    "nearest_neighbor": _nearest_neighbor,
    "connected": _connected,
    "collisions": _collisions,
    "time_outside": _time_outside,
    "flock_separation": _flock_separation,
}

_JUDGES = {
    "hold_error": _hold_error,
    "waypoints_passed": _waypoints_passed,
    "velocity_rms": _velocity_rms,
    "landed_disarmed": _landed_disarmed,
    "no_crash": _no_crash,
    "inside_arena": _inside_arena,
    "min_separation": _min_separation,
    "statustext": _statustext,
    "mode_reached": _mode_reached,
    "motors_off": _motors_off,
    "offset_error": _offset_error,
    "mission_time": _mission_time,
    "task_waypoints": _task_waypoints,
    "task_fitness": _task_fitness,
}
