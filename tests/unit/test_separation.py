"""The separation core: half-space projection, neighbour beliefs (uncertainty growth with data
age), the margin and cell faces against hand-computed cases, setpoint shaping per setpoint kind,
and closed-loop kinematic encounters (one point for two, a swap, a stale neighbour)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.optimize import minimize

from autopilot.guidance.halfspace import project
from autopilot.guidance.maneuvers import GoTo
from autopilot.guidance.neighbor_belief import BeliefConfig, belief, beliefs, uncertainty_m
from autopilot.guidance.separation import (
    SEPARATION_PARAMS,
    STICK_OVERRIDE_ALL,
    STICK_OVERRIDE_ASSISTED,
    STICK_WARN,
    SeparationConfig,
    SeparationFilter,
    clearances,
    overrides_pilot,
    required_distance_m,
    right_of,
    stale_obstruction,
)
from autopilot.guidance.trajectory import LegLimits
from autopilot.nav_state import NavState
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint

pytestmark = pytest.mark.unit

DEFAULTS = SeparationConfig.from_params(SEPARATION_PARAMS.defaults())
# The hand-computed cases: the cell keeps the keep-out alone (no tracking room), so D = 1 m.
HAND = replace(DEFAULTS, tracking_m=0.0)
CFG = replace(HAND, sidestep_m=0.0)  # sidestep off unless a test is about it
Z = -1.5
HERE = np.array([0.0, 0.0, Z])


@dataclass(frozen=True)
class Fix:
    sysid: int
    measured_us: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray


def fix(sysid: int, pos, vel=(0.0, 0.0, 0.0), measured_us: int = 0) -> Fix:
    return Fix(sysid, measured_us, np.array(pos, dtype=float), np.array(vel, dtype=float))


def fresh(sysid: int, pos, vel=(0.0, 0.0, 0.0), cfg: SeparationConfig = CFG):
    return belief(fix(sysid, pos, vel), 0, cfg.belief)


# ------------------------------------------------------------------ projection
def test_projection_of_a_feasible_point_is_the_point() -> None:
    p = project(np.array([0.0, 0, 0]), np.array([[1.0, 0, 0]]), np.array([-1.0]))
    assert p.feasible and p.active == ()
    np.testing.assert_array_equal(p.point, [0, 0, 0])


def test_projection_onto_one_and_two_faces_by_hand() -> None:
    # x >= 1: (0, 2, 3) -> (1, 2, 3).
    p = project(np.array([0.0, 2, 3]), np.array([[1.0, 0, 0]]), np.array([1.0]))
    np.testing.assert_allclose(p.point, [1, 2, 3])
    assert p.active == (0,) and p.multipliers == pytest.approx((1.0,))
    # x >= 1 and y >= 1 from the origin: the corner (1, 1, 0).
    p = project(np.zeros(3), np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([1.0, 1.0]))
    np.testing.assert_allclose(p.point, [1, 1, 0])
    # x >= 1 and x + y >= 0 from (0, -5): the foot on x + y = 0, (2.5, -2.5), has x >= 1, so
    # only the second face is active.
    n = np.array([[1.0, 0, 0], [1, 1, 0]]) / np.array([[1.0], [math.sqrt(2)]])
    p = project(np.array([0.0, -5, 0]), n, np.array([1.0, 0.0]))
    np.testing.assert_allclose(p.point, [2.5, -2.5, 0], atol=1e-12)
    assert p.active == (1,)
    # From (0, -0.5) the foot on x = 1, (1, -0.5), has x + y >= 0: only the first is active.
    p = project(np.array([0.0, -0.5, 0]), n, np.array([1.0, 0.0]))
    np.testing.assert_allclose(p.point, [1.0, -0.5, 0], atol=1e-12)
    assert p.active == (0,)
    # From (-3, -3) each foot violates the other face: the corner (1, -1), with
    # (4, 2) = 2 * (1, 0) + 2 sqrt(2) * (1, 1) / sqrt(2).
    p = project(np.array([-3.0, -3.0, 0]), n, np.array([1.0, 0.0]))
    np.testing.assert_allclose(p.point, [1.0, -1.0, 0], atol=1e-12)
    assert dict(zip(p.active, p.multipliers, strict=True)) == pytest.approx(
        {0: 2.0, 1: 2 * math.sqrt(2)}
    )


def test_projection_reports_an_empty_cell() -> None:
    p = project(np.zeros(3), np.array([[1.0, 0, 0], [-1.0, 0, 0]]), np.array([1.0, 1.0]))
    assert not p.feasible


def test_projection_agrees_with_a_general_solver() -> None:
    rng = np.random.default_rng(4)
    for _ in range(60):
        m = int(rng.integers(1, 7))
        normals = rng.normal(size=(m, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        offsets = rng.normal(size=m)
        g = rng.normal(size=3) * 2
        ours = project(g, normals, offsets)
        ref = minimize(
            lambda x, g=g: float((x - g) @ (x - g)),
            g,
            constraints=[{"type": "ineq", "fun": lambda x, n=normals, b=offsets: n @ x - b}],
            method="SLSQP",
            options={"ftol": 1e-12, "maxiter": 500},
        )
        if ref.success and np.all(normals @ ref.x - offsets >= -1e-7):
            assert ours.feasible
            np.testing.assert_allclose(ours.point, ref.x, atol=1e-5)


# ------------------------------------------------------------------ beliefs
def test_uncertainty_grows_with_the_square_of_age_up_to_its_cap() -> None:
    cfg = BeliefConfig(stale_s=1.0, accel_bound_mps2=2.0, uncertainty_max_m=1.0)
    assert uncertainty_m(0.0, cfg) == 0.0
    assert uncertainty_m(0.2, cfg) == pytest.approx(0.04)  # 0.5 * 2 * 0.2^2
    assert uncertainty_m(0.5, cfg) == pytest.approx(0.25)
    assert uncertainty_m(5.0, cfg) == 1.0
    ages = np.linspace(0.0, 3.0, 31)
    assert np.all(np.diff([uncertainty_m(a, cfg) for a in ages]) >= 0.0)


def test_a_fix_is_carried_on_its_velocity_until_it_is_stale() -> None:
    cfg = BeliefConfig(stale_s=1.0, accel_bound_mps2=2.0, uncertainty_max_m=1.0)
    f = fix(3, (1.0, 0.0, Z), (0.5, 0.0, 0.0), measured_us=1_000_000)
    b = belief(f, 1_200_000, cfg)  # 0.2 s old
    np.testing.assert_allclose(b.pos_ned_m, [1.1, 0.0, Z])
    assert not b.stale and b.age_s == pytest.approx(0.2)
    b = belief(f, 4_000_000, cfg)  # 3 s old: an obstacle where it was after 1 s, not flying on
    np.testing.assert_allclose(b.pos_ned_m, [1.5, 0.0, Z])
    np.testing.assert_array_equal(b.vel_ned_mps, np.zeros(3))
    assert b.stale and b.uncertainty_m == cfg.uncertainty_max_m
    no_vel = belief(fix(4, (0.0, 1.0, Z), (math.nan,) * 3), 500_000, cfg)
    assert not no_vel.velocity_known
    np.testing.assert_allclose(no_vel.pos_ned_m, [0.0, 1.0, Z])


def test_beliefs_skip_fixes_without_a_position() -> None:
    out = beliefs([fix(5, (0, 0, Z)), fix(2, (math.nan, 0, Z)), fix(1, (1, 0, Z))], 0, CFG.belief)
    assert [b.sysid for b in out] == [1, 5]


# ------------------------------------------------------------------ margin and faces
def test_required_distance_grows_with_closing_speed_times_age_plus_reaction() -> None:
    assert required_distance_m(1.0, 0.0, 0.5, 0.3, 0.0) == 1.0
    assert required_distance_m(1.0, 1.4, 0.05, 0.3, 0.01) == pytest.approx(1.0 + 1.4 * 0.35 + 0.01)
    assert required_distance_m(1.0, -2.0, 0.5, 0.3, 0.0) == 1.0  # opening: no margin
    # Staleness: the same approach on 200 ms older data keeps 0.28 m more.
    a = required_distance_m(1.0, 1.4, 0.0, 0.3, 0.0)
    b = required_distance_m(1.0, 1.4, 0.2, 0.3, 0.0)
    assert b - a == pytest.approx(0.28)


def test_fresh_neighbour_face_is_the_buffered_voronoi_face() -> None:
    # Me at the origin, a fresh neighbour 2 m north, both still: D = 1, b = (2 + 1) / 2 = 1.5,
    # the face n . x >= n . p_j + b with n = south: -x >= -2 + 1.5, i.e. x <= 0.5.
    (f,) = clearances(1, np.array([0.0, 0, Z]), np.zeros(3), [fresh(2, (2.0, 0, Z))], CFG)
    np.testing.assert_allclose(f.normal, [-1, 0, 0])
    assert f.distance_m == 2.0 and f.required_m == 1.0
    assert f.offset == pytest.approx(-0.5)
    # Closing head-on at 0.7 m/s each (age 0): D = 1 + 1.4 * 0.3 = 1.42, x <= 2 - 1.71 = 0.29.
    (f,) = clearances(
        1, np.array([0.0, 0, Z]), np.array([0.7, 0, 0]), [fresh(2, (2.0, 0, Z), (-0.7, 0, 0))], CFG
    )
    assert f.closing_mps == pytest.approx(1.4)
    assert f.required_m == pytest.approx(1.42)
    assert -f.offset == pytest.approx(2.0 - 1.71)


def test_stale_neighbour_face_takes_full_responsibility_and_never_lets_me_closer() -> None:
    cfg = HAND
    stale = belief(fix(2, (2.0, 0, Z)), 3_000_000, cfg.belief)  # 3 s old: u = 1.0 m
    assert stale.stale
    (f,) = clearances(1, HERE, np.zeros(3), [stale], cfg)
    assert f.required_m == pytest.approx(2.0)
    assert -f.offset == pytest.approx(0.0)  # x <= 0: not one step closer
    near = belief(fix(2, (0.8, 0, Z)), 3_000_000, cfg.belief)
    (f,) = clearances(1, HERE, np.zeros(3), [near], cfg)
    assert -f.offset == pytest.approx(0.0)  # closer than D already: hold the distance


def test_the_cell_keeps_tracking_room_beyond_the_keep_out() -> None:
    # The defaults: D = keep-out 1 m + tracking room 0.1 m; a still neighbour 2 m north gives
    # b = (2 + 1.1) / 2 = 1.55, the face x <= 0.45.
    cfg = replace(DEFAULTS, sidestep_m=0.0)
    (f,) = clearances(1, HERE, np.zeros(3), [fresh(2, (2.0, 0, Z), cfg=cfg)], cfg)
    assert cfg.least_m == pytest.approx(1.1)
    assert f.required_m == pytest.approx(1.1)
    assert -f.offset == pytest.approx(0.45)


def test_right_of_in_ned() -> None:
    np.testing.assert_allclose(right_of(np.array([1.0, 0, 0])), [0, 1, 0])  # north -> east
    np.testing.assert_allclose(right_of(np.array([0.0, 2, 0])), [-1, 0, 0])  # east -> south
    np.testing.assert_array_equal(right_of(np.array([0.0, 0, 1])), np.zeros(3))


def test_stick_policy() -> None:
    assert not overrides_pilot(STICK_WARN, attitude_mode=False)
    assert overrides_pilot(STICK_OVERRIDE_ASSISTED, attitude_mode=False)
    assert not overrides_pilot(STICK_OVERRIDE_ASSISTED, attitude_mode=True)  # MANUAL: warn only
    assert overrides_pilot(STICK_OVERRIDE_ALL, attitude_mode=True)


def test_config_from_the_registry_defaults() -> None:
    cfg = SeparationConfig.from_params(ParamRegistry([SEPARATION_PARAMS]))
    assert cfg == DEFAULTS and cfg.enabled and cfg.keep_out_m == 1.0
    assert cfg.belief == BeliefConfig(cfg.stale_s, cfg.accel_bound_mps2, cfg.uncertainty_max_m)
    assert all(len(s.name) <= 16 for s in SEPARATION_PARAMS)


# ------------------------------------------------------------------ shaping per setpoint kind
NORTH = [fresh(2, (2.0, 0.0, Z))]  # face x <= 0.5 for a still vehicle at the origin


def shape(sp: Setpoint, nbs=NORTH, vel=None, cfg=CFG, override=None, f=None):
    f = f or SeparationFilter(1)
    vel = np.zeros(3) if vel is None else vel
    return f.shape(0, 0.01, HERE, vel, sp, nbs, cfg, override), f


def test_position_goal_beyond_the_face_is_projected_and_its_feed_forward_dropped() -> None:
    sp = Setpoint(pos_ned_m=np.array([1.0, 0.3, Z]), vel_ned_mps=np.array([0.5, 0, 0]))
    out, f = shape(sp)
    np.testing.assert_allclose(out.pos_ned_m, [0.5, 0.3, Z])
    np.testing.assert_array_equal(out.vel_ned_mps, np.zeros(3))
    assert f.status.shaped and f.status.blocked_by == 2 and f.status.nearest_m == 2.0


def test_position_goal_inside_the_cell_keeps_its_point_but_not_all_its_feed_forward() -> None:
    # Goal x = 0.3 is inside (x <= 0.5); 1 s of 0.5 m/s would end at 0.8: scaled to 0.2 / 0.5.
    sp = Setpoint(pos_ned_m=np.array([0.3, 0, Z]), vel_ned_mps=np.array([0.5, 0, 0]))
    out, f = shape(sp)
    np.testing.assert_array_equal(out.pos_ned_m, sp.pos_ned_m)
    np.testing.assert_allclose(out.vel_ned_mps, [0.2, 0, 0])
    assert f.status.shaped and f.status.blocked_by == 0
    clear = Setpoint(pos_ned_m=np.array([0.3, 0, Z]), vel_ned_mps=np.array([0.0, 0.5, 0]))
    assert shape(clear)[0] is clear  # moving along the face: untouched


def test_velocity_setpoint_leads_to_a_goal_one_horizon_ahead() -> None:
    out, _ = shape(Setpoint(vel_ned_mps=np.array([1.0, 0.0, 0.0]), yaw_rad=0.3))
    np.testing.assert_allclose(out.vel_ned_mps, [0.5, 0.0, 0.0])  # (0.5 - 0) / 1 s
    assert out.yaw_rad == 0.3 and out.pos_ned_m is None
    away = Setpoint(vel_ned_mps=np.array([-1.0, 0.0, 0.0]))
    assert shape(away)[0] is away


def test_too_close_is_pushed_back_out() -> None:
    # 0.6 m from a still neighbour: b = (0.6 + 1) / 2 = 0.8, so the face is x <= -0.2.
    out, _ = shape(Setpoint(pos_ned_m=HERE.copy()), nbs=[fresh(2, (0.6, 0, Z))])
    np.testing.assert_allclose(out.pos_ned_m, [-0.2, 0, Z], atol=1e-12)


def test_pilot_in_manual_is_warned_not_overridden() -> None:
    sp = Setpoint(roll_rad=0.0, pitch_rad=-0.2, thrust_frac=0.5)
    out, f = shape(sp, vel=np.array([0.8, 0, 0]), override=False)
    assert out is sp
    assert [e.text for e in f.take_events()] == ["Proximity: 2 at 2.0 m"]
    # Closing at 0.8 m/s: D = 1 + 0.8 * 0.3 = 1.24, the face x <= 2 - 1.62 = 0.38.
    out, f = shape(sp, vel=np.array([0.8, 0, 0]), override=True, f=f)
    np.testing.assert_allclose(out.vel_ned_mps[:2], [0.38, 0.0])
    assert math.isnan(out.vel_ned_mps[2]) or out.vel_ned_mps[2] == 0.0
    assert out.roll_rad is None and out.pitch_rad is None and out.thrust_frac is None


def test_altctl_keeps_its_altitude_loop_when_the_horizontal_is_overridden() -> None:
    sp = Setpoint(
        pos_ned_m=np.array([math.nan, math.nan, Z]),
        vel_ned_mps=np.array([math.nan, math.nan, 0.0]),
        roll_rad=0.0,
        pitch_rad=-0.2,
    )
    out, _ = shape(sp, vel=np.array([0.9, 0, 0]), override=True)  # D = 1.27: x <= 0.365
    np.testing.assert_allclose(out.vel_ned_mps[:2], [0.365, 0.0])
    assert out.pos_ned_m[2] == Z and out.roll_rad is None


def test_boxed_in_holds_and_says_so() -> None:
    boxed = [fresh(2, (0.8, 0, Z)), fresh(3, (-0.8, 0, Z))]  # faces x <= -0.1 and x >= 0.1
    f = SeparationFilter(1)
    out = f.shape(
        0, 0.01, HERE, np.zeros(3), Setpoint(vel_ned_mps=np.array([0.3, 0, 0])), boxed, CFG
    )
    assert out.vel_ned_mps is not None
    np.testing.assert_allclose(out.vel_ned_mps, np.zeros(3))
    assert f.status.boxed_in
    assert [e.text for e in f.take_events()] == ["Separation: boxed in, holding"]


def test_disabled_or_idle_or_alone_is_untouched() -> None:
    sp = Setpoint(pos_ned_m=np.array([1.0, 0, Z]))
    assert shape(sp, cfg=replace(DEFAULTS, enabled=False))[0] is sp
    assert shape(sp, nbs=[])[0] is sp
    idle = Setpoint(idle=True)
    assert shape(idle)[0] is idle


def test_sidestep_to_the_right_head_on() -> None:
    # Flying north at a neighbour 1.8 m ahead: the face is 0.4 m ahead, within SEP_SIDESTEP
    # 0.5 m, so the goal moves right (east): (1 - 0.4 / 0.5)^2 * 0.5 = 0.02 m.
    cfg = replace(HAND, sidestep_m=0.5)
    out, _ = shape(
        Setpoint(vel_ned_mps=np.array([1.0, 0, 0])), nbs=[fresh(2, (1.8, 0, Z))], cfg=cfg
    )
    assert out.vel_ned_mps[1] == pytest.approx(0.02)
    assert out.vel_ned_mps[0] == pytest.approx(0.4)


def test_stale_obstruction_refuses_a_move_towards_an_old_fix() -> None:
    cfg = HAND
    old = belief(fix(7, (3.0, 0.0, Z)), 5_000_000, cfg.belief)
    new = belief(fix(8, (3.0, 0.0, Z)), 0, cfg.belief)
    assert stale_obstruction(HERE, np.array([5.0, 0, Z]), [old], cfg) is old
    assert stale_obstruction(HERE, np.array([-5.0, 0, Z]), [old], cfg) is None  # away
    assert stale_obstruction(HERE, np.array([0.0, 5.0, Z]), [old], cfg) is None  # passes 3 m off
    assert stale_obstruction(HERE, np.array([5.0, 0, Z]), [new], cfg) is None  # fresh: shaping
    assert (
        stale_obstruction(HERE, np.array([5.0, 0, Z]), [old], replace(DEFAULTS, enabled=False))
        is None
    )


# ------------------------------------------------------------------ closed loop (kinematic)
class Kinematic:
    """A vehicle that tracks a setpoint like the cascaded PID does in the small: position P
    (0.95 1/s) plus feed-forward, speed limit 0.7 m/s, first-order velocity lag 0.3 s."""

    def __init__(self, sysid: int, pos) -> None:
        self.sysid = sysid
        self.pos = np.array(pos, dtype=float)
        self.vel = np.zeros(3)
        self.filter = SeparationFilter(sysid)

    def step(self, sp: Setpoint, dt: float) -> None:
        cmd = np.zeros(3)
        for i in range(3):
            p = math.nan if sp.pos_ned_m is None else sp.pos_ned_m[i]
            v = math.nan if sp.vel_ned_mps is None else sp.vel_ned_mps[i]
            ff = v if math.isfinite(v) else 0.0
            cmd[i] = 0.95 * (p - self.pos[i]) + ff if math.isfinite(p) else ff
        speed = np.linalg.norm(cmd)
        if speed > 0.7:
            cmd *= 0.7 / speed
        self.vel += (cmd - self.vel) * dt / 0.3
        self.pos += self.vel * dt


def nav(v: Kinematic, t_us: int) -> NavState:
    return NavState(
        t_us, v.pos.copy(), v.vel.copy(), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3)
    )


def encounter(starts, goals, sim_s=40.0, cfg=None, age_s=0.06, dt=0.02):
    """Vehicles fly GoTo legs to their goals; each sees the others as fixes age_s old."""
    cfg = cfg or DEFAULTS
    fleet = [Kinematic(i + 1, p) for i, p in enumerate(starts)]
    lim = LegLimits(
        speed_xy_mps=0.6, speed_up_mps=0.5, speed_down_mps=0.5, accel_mps2=1.0, max_lead_m=1.0
    )
    legs = [
        GoTo(v.pos.copy(), np.array(g, float), lim, 0.3) for v, g in zip(fleet, goals, strict=True)
    ]
    history: list[np.ndarray] = []  # positions per step, to serve delayed fixes
    lag = round(age_s / dt)
    dmin = math.inf
    texts: list[tuple[int, str]] = []
    for k in range(round(sim_s / dt)):
        t_us = round(k * dt * 1e6)
        history.append(np.array([v.pos for v in fleet]))
        seen = history[max(0, len(history) - 1 - lag)]
        seen_t = round(max(0, k - lag) * dt * 1e6)
        for i, v in enumerate(fleet):
            fixes = [
                fix(o.sysid, seen[j], (0.0, 0.0, 0.0), seen_t)
                for j, o in enumerate(fleet)
                if j != i
            ]
            track = legs[i].step(dt, nav(v, t_us))
            sp = Setpoint(pos_ned_m=track.pos_ned_m, vel_ned_mps=track.vel_ned_mps)
            nbs = beliefs(fixes, t_us, cfg.belief)
            shaped = v.filter.shape(
                t_us, dt, v.pos, v.vel, sp, nbs, cfg, target_ned_m=legs[i].end_ned_m
            )
            texts += [(v.sysid, e.text) for e in v.filter.take_events()]
            v.step(shaped, dt)
        for a, b in itertools.combinations(fleet, 2):
            dmin = min(dmin, float(np.linalg.norm(a.pos - b.pos)))
    return fleet, dmin, texts


def test_two_sent_to_one_point_keep_the_keep_out_and_the_higher_id_yields() -> None:
    fleet, dmin, texts = encounter([(-2.0, 0, Z), (2.0, 0, Z)], [(0.0, 0, Z), (0.0, 0, Z)], 20.0)
    assert dmin >= DEFAULTS.keep_out_m, dmin
    assert (2, "Deadlock with 1: yielding") in texts
    assert (1, "Deadlock with 2: holding") in texts
    assert np.linalg.norm(fleet[0].pos - [0.0, 0, Z]) < 0.1  # vehicle 1 got the point
    assert np.linalg.norm(fleet[1].pos - [0.0, 0, Z]) >= DEFAULTS.keep_out_m


def test_a_swap_passes_by_the_right_and_both_arrive() -> None:
    fleet, dmin, _ = encounter([(-2.0, 0, Z), (2.0, 0, Z)], [(2.0, 0, Z), (-2.0, 0, Z)], 20.0)
    assert dmin >= DEFAULTS.keep_out_m, dmin
    assert np.linalg.norm(fleet[0].pos - [2.0, 0, Z]) < 0.1
    assert np.linalg.norm(fleet[1].pos - [-2.0, 0, Z]) < 0.1


def test_four_crossing_at_the_centre_stay_apart() -> None:
    starts = [(-2.5, 0, Z), (2.5, 0, Z), (0, -2.5, Z), (0, 2.5, Z)]
    goals = [(2.5, 0, Z), (-2.5, 0, Z), (0, 2.5, Z), (0, -2.5, Z)]
    fleet, dmin, _ = encounter(starts, goals, 40.0, age_s=0.26)
    assert dmin >= DEFAULTS.keep_out_m, dmin
    for v, g in zip(fleet, goals, strict=True):
        assert np.linalg.norm(v.pos - g) < 0.3


def test_negative_control_without_separation_collides() -> None:
    _, dmin, _ = encounter(
        [(-2.0, 0, Z), (2.0, 0, Z)],
        [(0.0, 0, Z), (0.0, 0, Z)],
        cfg=replace(DEFAULTS, enabled=False),
    )
    assert dmin < 0.342
