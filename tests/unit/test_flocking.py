"""The flocking rules: Olfati-Saber's functions and Reynolds' terms against hand-computed cases,
the arena and stale neighbours as beta agents, the reference, the limits, the altitude band and
layers, the yaw policies, and closed-loop kinematic flocks (a lattice, a formation migrating)
shaped by the separation core."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from autopilot.commander.params import COMMANDER_PARAMS, CommanderParams
from autopilot.commander_api import FlockOffset, FlockReference, FlockYawPolicy
from autopilot.guidance.flocking import (
    FLOCK_PARAMS,
    FLOCKING,
    HOLD_NO_LEADER,
    HOLD_STALE,
    FlockConfig,
    FlockOutput,
    FlockRules,
    action_alpha,
    bump,
    clamp_to_band,
    layer_altitude_m,
    migration_velocity,
    reference_of,
    reynolds_terms,
    sigma_norm,
    sigmoid,
    virtual_agents,
)
from autopilot.guidance.neighbor_belief import NeighborBelief, belief
from autopilot.guidance.separation import SEPARATION_PARAMS, SeparationConfig, SeparationFilter
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from tests.unit.test_separation import Fix

pytestmark = pytest.mark.unit

CFG = FlockConfig.from_params(CommanderParams({}))
SEP = SeparationConfig.from_params(SEPARATION_PARAMS.defaults())
Z = -2.0
ORIGIN = np.array([0.0, 0.0, Z])


def formation(
    offset=(0.0, 0.0, 0.0),
    reference=FlockReference.CENTROID,
    leader=0,
    yaw=FlockYawPolicy.HOLD,
    yaw_rad=0.0,
) -> FlockOffset:
    return FlockOffset(reference, leader, yaw, yaw_rad, np.array(offset, dtype=float))


def nb(sysid, pos, vel=(0.0, 0.0, 0.0), stale=False, unc=0.0) -> NeighborBelief:
    return NeighborBelief(
        sysid, np.array(pos, float), np.array(vel, float), 2.0 if stale else 0.02, unc, stale, True
    )


def sn(d: float) -> float:
    """The sigma-norm of a distance, by hand: (sqrt(1 + 0.1 d^2) - 1) / 0.1."""
    return (math.sqrt(1.0 + 0.1 * d * d) - 1.0) / 0.1


def test_sigma_norm_bump_sigmoid_by_hand() -> None:
    assert float(sigma_norm(np.array([3.0, 4.0, 0.0]))) == pytest.approx((math.sqrt(3.5) - 1) / 0.1)
    assert float(bump(np.array(0.1), 0.2)) == 1.0
    assert float(bump(np.array(0.6), 0.2)) == pytest.approx(0.5)  # (1 + cos(pi/2)) / 2
    assert float(bump(np.array(1.0), 0.2)) == pytest.approx(0.0)
    assert float(bump(np.array(1.5), 0.2)) == 0.0
    assert float(sigmoid(np.array(1.0))) == pytest.approx(1 / math.sqrt(2))
    # phi_a is zero at the spacing, negative inside it, zero past the neighbour radius.
    d_a, r_a = sn(1.8), sn(3.0)
    assert float(action_alpha(np.array(d_a), d_a, r_a)) == pytest.approx(0.0)
    assert float(action_alpha(np.array(sn(1.0)), d_a, r_a)) < 0.0
    assert float(action_alpha(np.array(sn(3.5)), d_a, r_a)) == 0.0


def test_separation_of_a_close_neighbour_by_hand() -> None:
    # Neighbour 1.0 m north (inside the 1.8 m spacing, on the bump's plateau):
    # phi = sigma1(sn(1) - sn(1.8)) along the unit vector north: it points south.
    sep, coh, ali = reynolds_terms(ORIGIN, np.zeros(3), [nb(2, (1.0, 0, Z))], CFG)
    s = sn(1.0) - sn(1.8)
    assert sep[0] == pytest.approx(s / math.sqrt(1 + s * s))  # about -0.714
    # Closer, a stronger push (the paper's sigma-gradient would fade here).
    closer, _, _ = reynolds_terms(ORIGIN, np.zeros(3), [nb(2, (0.5, 0, Z))], CFG)
    assert closer[0] < sep[0]
    assert sep[0] < 0 and sep[1] == 0 and sep[2] == 0
    np.testing.assert_array_equal(coh, np.zeros(3))
    np.testing.assert_array_equal(ali, np.zeros(3))


def test_cohesion_of_a_far_neighbour_by_hand() -> None:
    # Neighbour 2.5 m east: beyond the spacing, inside the 3 m radius, on the bump's tail.
    sep, coh, _ = reynolds_terms(ORIGIN, np.zeros(3), [nb(2, (0, 2.5, Z))], CFG)
    s, r_a = sn(2.5), sn(3.0)
    rho = 0.5 * (1 + math.cos(math.pi * (s / r_a - 0.2) / 0.8))
    phi = rho * (s - sn(1.8)) / math.sqrt(1 + (s - sn(1.8)) ** 2)
    assert coh[1] == pytest.approx(phi)  # about 0.204
    np.testing.assert_array_equal(sep, np.zeros(3))
    # Past the neighbour radius nobody counts.
    sep, coh, ali = reynolds_terms(ORIGIN, np.zeros(3), [nb(2, (0, 3.5, Z), (1, 0, 0))], CFG)
    assert not sep.any() and not coh.any() and not ali.any()


def test_alignment_is_the_mean_velocity_difference() -> None:
    near = [nb(2, (1.0, 0, Z), (1.0, 0, 0)), nb(3, (-1.0, 0, Z), (0, 1.0, 0))]
    _, _, ali = reynolds_terms(ORIGIN, np.array([0.2, 0, 0]), near, CFG)
    np.testing.assert_allclose(ali, [(0.8 - 0.2) / 2, 0.5, 0.0])


def test_wall_repels_by_hand_and_the_middle_is_free() -> None:
    # 0.5 m from the fence line (5.5 m) at 2 m altitude: only the wall acts.
    u = virtual_agents(np.array([5.0, 0, Z]), np.zeros(3), [], CFG)
    s, d_b = sn(0.5), sn(1.5)
    phi = (s - d_b) / math.sqrt(1 + (s - d_b) ** 2) - 1.0
    assert u[0] == pytest.approx(phi)  # about -1.686
    assert u[1] == pytest.approx(0.0) and u[2] == pytest.approx(0.0)
    np.testing.assert_allclose(virtual_agents(ORIGIN, np.zeros(3), [], CFG), np.zeros(3))
    # Near the floor: pushed up (negative z).
    assert virtual_agents(np.array([0.0, 0, -0.5]), np.zeros(3), [], CFG)[2] < 0.0
    # Flying into the wall is damped: the velocity term takes the normal part away.
    into = virtual_agents(np.array([5.0, 0, Z]), np.array([0.5, 0.3, 0]), [], CFG)
    assert into[0] < u[0] and into[1] == pytest.approx(0.0, abs=1e-12)


def test_stale_neighbour_is_a_sphere_obstacle_by_hand() -> None:
    # A stale neighbour 2 m north: a sphere of the keep-out (1 m) + its uncertainty (0 here);
    # its nearest surface point is 1 m away.
    u = virtual_agents(ORIGIN, np.zeros(3), [nb(5, (2.0, 0, Z), stale=True)], CFG)
    s, d_b = sn(1.0), sn(1.5)
    phi = (s - d_b) / math.sqrt(1 + (s - d_b) ** 2) - 1.0
    assert u[0] == pytest.approx(phi)  # about -1.502
    # More uncertainty, a bigger sphere, a stronger push.
    bigger = virtual_agents(ORIGIN, np.zeros(3), [nb(5, (2.0, 0, Z), stale=True, unc=0.5)], CFG)
    assert bigger[0] < u[0]


def test_reference_centroid_and_leader() -> None:
    members = [nb(2, (2.0, 0, Z), (0.4, 0, 0)), nb(3, (0, 3.0, Z), (0.2, 0, 0))]
    ref = reference_of(1, ORIGIN, np.zeros(3), members, None)
    assert ref is not None
    pos, vel = ref
    np.testing.assert_allclose(pos, [2 / 3, 1.0, Z])
    np.testing.assert_allclose(vel, [0.2, 0, 0])
    lead = formation(reference=FlockReference.LEADER, leader=3)
    ref = reference_of(1, ORIGIN, np.zeros(3), members, lead)
    assert ref is not None
    pos, vel = ref
    np.testing.assert_allclose(pos, [0, 3.0, Z])
    np.testing.assert_allclose(vel, [0.2, 0, 0])
    assert reference_of(1, ORIGIN, np.zeros(3), [], lead) is None


def test_migration_velocity_is_proportional_then_saturates() -> None:
    ref = np.array([0.0, 0, Z])
    np.testing.assert_allclose(migration_velocity(ref, np.array([0.4, 0, Z]), CFG), [0.2, 0, 0])
    np.testing.assert_allclose(migration_velocity(ref, np.array([0, 5.0, Z]), CFG), [0, 0.4, 0])
    np.testing.assert_array_equal(migration_velocity(ref, None, CFG), np.zeros(3))
    np.testing.assert_allclose(clamp_to_band(np.array([0, 0, -5.0]), CFG), [0, 0, -3.0])


def test_layers_by_system_id_within_the_band() -> None:
    assert [layer_altitude_m(i, CFG) for i in (1, 2, 3, 4, 5)] == [1.0, 2.0, 3.0, 1.0, 2.0]


def test_stale_feed_holds_at_the_layer_and_a_lost_leader_holds_too() -> None:
    rules = FlockRules(2)
    out = rules.step(0.01, np.array([1.0, 1.0, Z]), np.zeros(3), [], False, None, None, CFG)
    assert out.state == HOLD_STALE and out.hold_ned_m is not None
    np.testing.assert_allclose(out.hold_ned_m, np.array([1.0, 1.0, -2.0]))  # sysid 2: layer 2.0 m
    np.testing.assert_array_equal(out.vel_ned_mps, np.zeros(3))
    lead = formation(reference=FlockReference.LEADER, leader=9)
    out = FlockRules(1).step(0.01, ORIGIN, np.zeros(3), [], True, lead, None, CFG)
    assert out.state == HOLD_NO_LEADER and out.hold_ned_m is not None


def test_command_is_speed_and_acceleration_limited_and_kept_in_the_band() -> None:
    rules = FlockRules(1)
    far_goal = np.array([50.0, 0, Z])
    cfg = replace(CFG, migrate_mps=3.0, goal_gain=5.0)
    outs = [rules.step(0.1, ORIGIN, np.zeros(3), [], True, None, far_goal, cfg) for _ in range(20)]
    speeds = [float(np.linalg.norm(o.vel_ned_mps)) for o in outs]
    assert speeds[0] == pytest.approx(0.1)  # 1 m/s^2 for 0.1 s
    assert np.all(np.diff(speeds) <= 0.1 + 1e-9)
    assert max(speeds) == pytest.approx(cfg.speed_max_mps)
    low = FlockRules(1)
    out = low.step(10.0, np.array([0, 0, -0.8]), np.zeros(3), [], True, None, None, CFG)
    assert out.vel_ned_mps[2] <= -CFG.goal_gain * 0.2 + 1e-9  # 0.2 m below the band: climbs


def test_yaw_policies() -> None:
    members = [nb(2, (1.5, 0, Z), (0.0, 0.5, 0))]
    vel = np.array([0.0, 0.5, 0])

    def yaw(form: FlockOffset | None) -> float:
        rules = FlockRules(1)
        rules.reset(vel, 0.3)
        return rules.step(0.01, ORIGIN, vel, members, True, form, None, CFG).yaw_rad

    assert yaw(None) == 0.3  # free flocking holds the heading
    assert yaw(formation(yaw=FlockYawPolicy.HOLD)) == 0.3
    assert yaw(formation(yaw=FlockYawPolicy.FIXED, yaw_rad=-1.0)) == -1.0
    assert yaw(formation(yaw=FlockYawPolicy.VELOCITY)) == pytest.approx(math.pi / 2)  # east
    # The centroid is 0.75 m north (more than 0.5 m away): face it.
    assert yaw(formation(yaw=FlockYawPolicy.REFERENCE)) == pytest.approx(0.0)
    alone = FlockRules(1)
    alone.reset(vel, 0.3)  # alone, the reference is where I am: keep the heading
    ref_yaw = formation(yaw=FlockYawPolicy.REFERENCE)
    out = alone.step(0.01, ORIGIN, vel, [], True, ref_yaw, None, CFG)
    assert out.yaw_rad == 0.3


def test_config_from_the_registry() -> None:
    cfg = FlockConfig.from_params(ParamRegistry(COMMANDER_PARAMS))
    assert cfg == CFG
    # The keep-out and the arena come from their own groups: the fence line is GF_RADIUS less
    # GF_MARGIN (6 - 0.5 m).
    assert cfg.keep_out_m == SEP.keep_out_m and cfg.arena_radius_m == 5.5
    assert all(len(s.name) <= 16 for s in FLOCK_PARAMS)


# ------------------------------------------------------------------ closed loop (kinematic)
@dataclass
class Agent:
    sysid: int
    pos: np.ndarray
    vel: np.ndarray
    rules: FlockRules
    sep: SeparationFilter
    out: FlockOutput | None = None
    cmd: np.ndarray | None = None


def fly_flock(
    starts,
    sim_s: float,
    formations=None,
    goal=None,
    cfg: FlockConfig = CFG,
    sep_cfg: SeparationConfig | None = None,
    dt: float = 0.02,
    lost: dict[int, float] | None = None,
):
    """Kinematic vehicles (first-order velocity lag 0.3 s) flying FLOCK's command through the
    separation core; every vehicle sees the others as fresh fixes. lost: sysid -> the time its
    mocap is lost: from then on it brakes to a stop and the others keep only its last fix (which
    goes stale). Yields each step's agents."""
    lost = lost or {}
    sep_cfg = sep_cfg or SEP
    bcfg = sep_cfg.belief
    agents = [
        Agent(i + 1, np.array(p, float), np.zeros(3), FlockRules(i + 1), SeparationFilter(i + 1))
        for i, p in enumerate(starts)
    ]
    formations = formations or [None] * len(agents)

    last: dict[int, Fix] = {}
    for k in range(round(sim_s / dt)):
        t_us = round(k * dt * 1e6)
        for a in agents:
            if a.sysid not in lost or t_us < lost[a.sysid] * 1e6:
                last[a.sysid] = Fix(a.sysid, t_us, a.pos.copy(), a.vel.copy())
        for a, form in zip(agents, formations, strict=True):
            if a.sysid in lost and t_us >= lost[a.sysid] * 1e6:
                a.cmd = np.zeros(3)  # its failsafe holds it where it is
                continue
            nbs = [belief(f, t_us, bcfg) for f in last.values() if f.sysid != a.sysid]
            a.out = a.rules.step(dt, a.pos, a.vel, nbs, True, form, goal, cfg)
            sp = a.sep.shape(
                t_us, dt, a.pos, a.vel, Setpoint(vel_ned_mps=a.out.vel_ned_mps), nbs, sep_cfg
            )
            a.cmd = np.zeros(3) if sp.vel_ned_mps is None else np.asarray(sp.vel_ned_mps)
        for a in agents:
            assert a.cmd is not None
            a.vel = a.vel + (a.cmd - a.vel) * dt / 0.3
            a.pos = a.pos + a.vel * dt
        yield agents


def pair_distances(agents) -> list[float]:
    return [float(np.linalg.norm(a.pos - b.pos)) for a, b in itertools.combinations(agents, 2)]


def test_free_flock_settles_near_its_spacing_and_stays_clear() -> None:
    rng = np.random.default_rng(2)
    starts = [(x, y, Z) for x, y in rng.uniform(-2.5, 2.5, size=(6, 2))]
    # Spread the random starts so that no two begin inside the keep-out.
    while min(math.dist(a, b) for a, b in itertools.combinations(starts, 2)) < 1.2:
        starts = [(x, y, Z) for x, y in rng.uniform(-2.5, 2.5, size=(6, 2))]
    dmin = math.inf
    for agents in fly_flock(starts, 15.0, dt=0.05):
        dmin = min(dmin, *pair_distances(agents))
    nearest = [min(np.linalg.norm(a.pos - b.pos) for b in agents if b is not a) for a in agents]
    assert dmin >= SEP.keep_out_m
    assert np.mean(nearest) == pytest.approx(CFG.sep_radius_m, abs=0.35), nearest


def test_formation_migrates_polarised_and_holds_its_offsets() -> None:
    offsets = [(-1.0, -1.0, 0), (-1.0, 1.0, 0), (1.0, -1.0, 0), (1.0, 1.0, 0)]  # a 2 m square
    starts = [(x - 3.0, y, Z) for x, y, _ in offsets]
    forms = [formation(o) for o in offsets]
    goal = np.array([3.0, 0.0, Z])
    polar, dmin = [], math.inf
    for k, agents in enumerate(fly_flock(starts, 28.0, forms, goal, dt=0.05)):
        v = np.array([a.vel for a in agents])
        speeds = np.linalg.norm(v, axis=1)
        if 2.0 < k * 0.05 < 10.0 and speeds.min() > 0.1:  # migrating
            polar.append(np.linalg.norm(v.sum(axis=0)) / speeds.sum())
        dmin = min(dmin, *pair_distances(agents))
    assert min(polar) >= 0.95
    errors = [a.out.offset_error_m for a in agents if a.out is not None]
    assert max(errors) < 0.2, errors
    centroid = np.mean([a.pos for a in agents], axis=0)
    assert np.linalg.norm(centroid - goal) < 0.2
    assert dmin >= 1.5  # the formation's own spacing, never squeezed


def test_separation_weight_zero_packs_the_flock_but_the_keep_out_holds() -> None:
    starts = [(-1.5, 0, Z), (1.5, 0, Z), (0, 1.5, Z), (0, -1.5, Z)]
    cfg = replace(CFG, w_sep=0.0, w_coh=2.0)
    dmin = math.inf
    for agents in fly_flock(starts, 15.0, cfg=cfg, dt=0.05):
        dmin = min(dmin, *pair_distances(agents))
    nearest = [min(np.linalg.norm(a.pos - b.pos) for b in agents if b is not a) for a in agents]
    assert np.mean(nearest) < CFG.sep_radius_m - 0.4  # no spacing without separation
    assert dmin >= SEP.keep_out_m  # and yet no gain overrides the keep-out


def test_flocking_state_and_outputs() -> None:
    out = FlockRules(1).step(0.01, ORIGIN, np.zeros(3), [nb(2, (1.0, 0, Z))], True, None, None, CFG)
    assert out.state == FLOCKING and out.heard == 1 and out.stale == 0
    assert out.nearest_m == pytest.approx(1.0) and math.isnan(out.offset_error_m)
    np.testing.assert_allclose(out.reference_ned_m, [0.5, 0, Z])


def test_a_neighbour_on_the_floor_is_an_obstacle_not_a_member() -> None:
    landed = [nb(2, (1.0, 0.0, -0.1))]
    out = FlockRules(1).step(0.01, ORIGIN, np.zeros(3), landed, True, None, None, CFG)
    assert out.heard == 1 and out.stale == 0  # heard, fresh,
    np.testing.assert_allclose(out.reference_ned_m, ORIGIN)  # but no member: no centroid on it
    assert virtual_agents(ORIGIN, np.zeros(3), landed, CFG)[0] < 0.0  # an obstacle: pushed off


def test_a_member_lost_from_a_centroid_formation_leaves_the_reference_where_it_was() -> None:
    """Three in formation about the centroid; when 3 goes stale the centroid of the members left
    would jump by 3's offset / 3: the bias takes it up, so the reference (and every target)
    stays put, and the targets are again where the formation had them."""
    offsets = {1: (1.0, 0.0, 0.0), 2: (-0.5, 1.0, 0.0), 3: (-0.5, -1.0, 0.0)}
    ref = np.array([2.0, 1.0, Z])
    rules = FlockRules(1)
    form = formation(offsets[1])
    fresh = [nb(i, ref + np.array(offsets[i])) for i in (2, 3)]
    out = rules.step(0.01, ref + np.array(offsets[1]), np.zeros(3), fresh, True, form, None, CFG)
    np.testing.assert_allclose(out.reference_ned_m, ref, atol=1e-12)
    gone = [fresh[0], nb(3, ref + np.array(offsets[3]), stale=True, unc=0.3)]
    out = rules.step(0.01, ref + np.array(offsets[1]), np.zeros(3), gone, True, form, None, CFG)
    np.testing.assert_allclose(out.reference_ned_m, ref, atol=1e-12)
    # By hand: the centroid of 1 and 2 is ref + (0.25, 0.5, 0); the bias is its opposite.
    np.testing.assert_allclose(rules.reference_bias_ned_m, [-0.25, -0.5, 0.0], atol=1e-12)
    assert out.offset_error_m == pytest.approx(0.0, abs=1e-12)
    # 3 comes back at its slot: the bias returns to zero.
    out = rules.step(0.01, ref + np.array(offsets[1]), np.zeros(3), fresh, True, form, None, CFG)
    np.testing.assert_allclose(rules.reference_bias_ned_m, 0.0, atol=1e-12)
    # A new formation command starts without a bias; so does a leader reference.
    rules.step(0.01, ref, np.zeros(3), gone, True, formation(offsets[1]), None, CFG)
    np.testing.assert_allclose(rules.reference_bias_ned_m, 0.0, atol=1e-12)
    lead = formation((0, 1, 0), reference=FlockReference.LEADER, leader=2)
    rules.step(0.01, ref, np.zeros(3), gone, True, lead, None, CFG)
    np.testing.assert_allclose(rules.reference_bias_ned_m, 0.0, atol=1e-12)


def test_a_formation_that_loses_a_member_flies_on_to_its_goal() -> None:
    """A 2 m square migrates; at 4 s vehicle 1 (rear left) loses its mocap and stops. The other
    three fly on to the goal in their slots, and keep clear of where 1 was last seen."""
    offsets = [(-1.0, -1.0, 0), (-1.0, 1.0, 0), (1.0, -1.0, 0), (1.0, 1.0, 0)]
    starts = [(x - 3.0, y, Z) for x, y, _ in offsets]
    forms = [formation(o) for o in offsets]
    goal = np.array([3.0, 0.0, Z])
    ghost_min = math.inf
    for agents in fly_flock(starts, 40.0, forms, goal, dt=0.05, lost={1: 4.0}):
        ghost_min = min(
            ghost_min, *(float(np.linalg.norm(a.pos - agents[0].pos)) for a in agents[1:])
        )
    flying = agents[1:]
    errors = [a.out.offset_error_m for a in flying if a.out is not None]
    assert max(errors) < 0.2, errors
    for a, off in zip(flying, offsets[1:], strict=True):
        # The reference stayed the whole flock's: each ends at the goal plus its own offset.
        assert np.linalg.norm(a.pos - (goal + np.array(off))) < 0.3, (a.sysid, a.pos)
    assert ghost_min >= SEP.keep_out_m
