"""Guidance building blocks: leg speed profiles, heading planner, landing profile, return plan,
offboard stream rules and the land detector, each judged in SI units on stepped time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.commander import COMMANDER_PARAMS
from autopilot.guidance.land_detector import LandDetector
from autopilot.guidance.maneuvers import LAND_PUSH_BELOW_HOME_M, GoTo, Land, Return, braking_point
from autopilot.guidance.offboard import OffboardStream, setpoint_problem
from autopilot.guidance.params import GUIDANCE_PARAMS, GuidanceConfig
from autopilot.guidance.trajectory import LegLimits, StraightLeg, YawPlanner
from autopilot.nav_state import NavState
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint

pytestmark = pytest.mark.unit

DT = 0.01
LIM = LegLimits(
    speed_xy_mps=1.0, speed_up_mps=0.5, speed_down_mps=0.4, accel_mps2=1.0, max_lead_m=1.0
)


def nav_at(pos: np.ndarray, vel: np.ndarray | None = None, t_us: int = 0) -> NavState:
    return NavState(
        t_us=t_us,
        pos_ned_m=np.asarray(pos, dtype=float),
        vel_ned_mps=np.zeros(3) if vel is None else np.asarray(vel, dtype=float),
        q_ned_frd=np.array([1.0, 0, 0, 0]),
        euler_rad=np.zeros(3),
        omega_frd_radps=np.zeros(3),
    )


def fly(leg: StraightLeg, follow: bool = True, max_s: float = 60.0) -> tuple[np.ndarray, float]:
    """Step a leg with a vehicle sitting on the carrot (or at the start); speeds and time taken."""
    speeds, t = [], 0.0
    vehicle = leg.start_ned_m.copy()
    while not leg.done and t < max_s:
        pos, vel = leg.step(DT, vehicle)
        if follow:
            vehicle = pos
        speeds.append(vel)
        t += DT
    return np.array(speeds), t


def test_horizontal_leg_is_a_trapezoid_and_ends_at_rest_on_the_point() -> None:
    leg = StraightLeg(np.array([0.0, 0.0, -1.0]), np.array([5.0, 0.0, -1.0]), LIM)
    speeds, t = fly(leg)
    horiz = np.hypot(speeds[:, 0], speeds[:, 1])
    assert horiz.max() == pytest.approx(1.0)
    accel = np.diff(horiz) / DT
    assert np.all(np.abs(accel) <= 1.0 + 1e-6)
    # 5 m at 1 m/s with 1 m/s^2 ramps at both ends: 5/1 + 1/1 = 6 s.
    assert t == pytest.approx(6.0, abs=0.05)
    np.testing.assert_allclose(leg.carrot_ned_m, [5.0, 0.0, -1.0], atol=1e-9)
    assert np.all(leg.velocity_ned_mps == 0.0)


def test_diagonal_leg_respects_horizontal_and_vertical_limits_together() -> None:
    leg = StraightLeg(np.zeros(3), np.array([2.0, 0.0, -2.0]), LIM)  # 45 deg climb
    speeds, _ = fly(leg)
    assert np.hypot(speeds[:, 0], speeds[:, 1]).max() <= 1.0 + 1e-9
    assert (-speeds[:, 2]).max() == pytest.approx(0.5)  # climb is the binding limit
    down = StraightLeg(np.zeros(3), np.array([0.0, 0.0, 3.0]), LIM)
    speeds, t = fly(down)
    assert speeds[:, 2].max() == pytest.approx(0.4)
    assert t == pytest.approx(3.0 / 0.4 + 0.4 / 1.0, abs=0.05)


def test_carrot_waits_for_a_vehicle_that_does_not_follow() -> None:
    leg = StraightLeg(np.zeros(3), np.array([10.0, 0.0, 0.0]), LIM)
    for _ in range(2000):
        leg.step(DT, np.zeros(3))
    assert 1.0 < leg.carrot_ned_m[0] < 2.0 * LIM.max_lead_m
    assert not leg.done


def test_speed_change_mid_leg_is_smooth() -> None:
    leg = StraightLeg(np.zeros(3), np.array([10.0, 0.0, 0.0]), LIM)
    vehicle = np.zeros(3)
    for _ in range(300):
        vehicle, _ = leg.step(DT, vehicle)
    leg.set_limits(LegLimits(0.5, 0.5, 0.4, 1.0, 1.0))
    speeds = []
    for _ in range(300):
        vehicle, vel = leg.step(DT, vehicle)
        speeds.append(vel[0])
    assert speeds[-1] == pytest.approx(0.5)
    assert leg.accel_ned_mps2[0] == 0.0


def test_limits_and_points_are_validated() -> None:
    with pytest.raises(ValueError, match="accel_mps2"):
        LegLimits(1.0, 0.5, 0.5, 0.0, 1.0)
    with pytest.raises(ValueError, match="leg end"):
        StraightLeg(np.zeros(3), np.array([1.0, np.nan, 0.0]), LIM)
    with pytest.raises(ValueError, match="dt_s"):
        StraightLeg(np.zeros(3), np.ones(3), LIM).step(-0.01, np.zeros(3))


def test_yaw_planner_turns_the_short_way_at_its_rate() -> None:
    yaw = YawPlanner(math.radians(170.0), math.radians(45.0))
    yaw.set_target(math.radians(-170.0))
    steps = 0
    while abs(yaw.yaw_rad - yaw.target_rad) > 1e-12 and steps < 1000:
        _, rate = yaw.step(DT)
        steps += 1
        if yaw.yaw_rad != yaw.target_rad:
            assert rate == pytest.approx(math.radians(45.0))
    # 20 degrees through +-180 at 45 deg/s: 0.44 s, not the 7.6 s the long way would take.
    assert steps * DT == pytest.approx(20.0 / 45.0, abs=DT)


def test_landing_descends_fast_then_slow_and_stops_pressing_below_home() -> None:
    cfg = GuidanceConfig.from_params(GUIDANCE_PARAMS.defaults())
    home = np.array([0.0, 0.0, 0.0])
    land = Land(np.array([1.0, 2.0, -3.0]), np.array([1.0, 2.0]), home, cfg)
    nav = nav_at(np.array([1.0, 2.0, -3.0]))
    zs, vzs = [], []  # zs: the setpoint height each step's speed was chosen at
    z_before = -3.0
    for _ in range(3000):
        track = land.step(DT, nav)
        zs.append(z_before)
        z_before = track.pos_ned_m[2]
        vzs.append(track.vel_ned_mps[2])
        np.testing.assert_allclose(track.pos_ned_m[:2], [1.0, 2.0])
    zs_arr, vzs_arr = np.array(zs), np.array(vzs)
    assert vzs_arr[np.asarray(zs_arr) < -2.0].max() == pytest.approx(cfg.descend_mps)
    assert vzs_arr[(zs_arr > -cfg.land_slow_alt_m) & (zs_arr < 0.0)].max() == pytest.approx(
        cfg.land_mps
    )
    assert zs_arr[-1] == pytest.approx(LAND_PUSH_BELOW_HOME_M) and vzs_arr[-1] == 0.0
    # Blind landing (estimator failsafe): horizontal axes not controlled.
    blind = Land(np.array([1.0, 2.0, -3.0]), None, home, cfg).step(DT, nav)
    assert np.all(np.isnan(blind.pos_ned_m[:2])) and np.all(blind.vel_ned_mps[:2] == 0.0)


def test_return_near_home_lands_straight_and_far_climbs_first() -> None:
    cfg = GuidanceConfig.from_params(GUIDANCE_PARAMS.defaults())
    near = Return(np.array([0.2, 0.1, -0.8]), np.zeros(3), cfg)
    assert near.phase == "land"
    far = Return(np.array([3.0, 0.0, -0.8]), np.zeros(3), cfg)
    assert far.phase == "climb"
    high = Return(np.array([3.0, 0.0, -2.5]), np.zeros(3), cfg)  # above RTL_RETURN_ALT already
    assert high.phase == "home"


def test_braking_point_is_where_a_constant_deceleration_stops() -> None:
    nav = nav_at(np.array([1.0, 0.0, -1.0]), np.array([2.0, 0.0, 0.0]))
    np.testing.assert_allclose(braking_point(nav, 1.0), [3.0, 0.0, -1.0])


def test_goto_arrives_only_within_the_acceptance_radius() -> None:
    goto = GoTo(np.zeros(3), np.array([1.0, 0.0, 0.0]), LIM, acceptance_m=0.305)
    for _ in range(500):
        goto.step(DT, nav_at(np.array([0.6, 0.0, 0.0])))
    assert goto.leg.done
    assert not goto.arrived(nav_at(np.array([0.69, 0.0, 0.0])))
    assert goto.arrived(nav_at(np.array([0.70, 0.0, 0.0])))


def test_offboard_stream_entry_needs_one_setpoint_at_most_half_a_second_old() -> None:
    stream = OffboardStream()
    sp = Setpoint(vel_ned_mps=np.zeros(3))
    assert not stream.fresh_for_entry(0, 2.0)  # nothing yet
    assert stream.push(0, sp) is None
    assert stream.fresh_for_entry(0, 2.0)  # MAVSDK's set_velocity_ned then start(): at once
    assert stream.fresh_for_entry(500_000, 2.0)  # 1 / 2 Hz old
    assert not stream.fresh_for_entry(500_001, 2.0)  # older: the stream went quiet
    assert stream.push(1_100_000, sp) is None
    assert stream.fresh_for_entry(1_100_000, 2.0)
    assert stream.push(1_000_000, sp) == "offboard setpoint older than last"
    assert setpoint_problem(Setpoint()) == "offboard setpoint empty"
    assert setpoint_problem(Setpoint(thrust_frac=1.5)) == "offboard thrust outside 0..1"
    assert setpoint_problem(Setpoint(yaw_rad=math.inf)) == "offboard yaw not finite"


def test_land_detector_needs_a_second_low_and_still() -> None:
    p = ParamRegistry(COMMANDER_PARAMS)
    det = LandDetector()
    home = np.zeros(3)
    assert not det.update(DT, nav_at(np.array([0, 0, -1.0])), home, p)
    assert not det.landed and det.ever_airborne
    t = 0.0
    while not det.update(DT, nav_at(np.array([0, 0, -0.05]), np.array([0, 0, 0.05])), home, p):
        t += DT
        assert t < 5.0
    assert t + DT == pytest.approx(1.0, abs=1e-6)  # LNDMC_TRIG_TIME
    # Sinking faster than LNDMC_Z_VEL_MAX near the floor is not a landing.
    det2 = LandDetector()
    det2.update(DT, nav_at(np.array([0, 0, -1.0])), home, p)
    for _ in range(300):
        assert not det2.update(DT, nav_at(np.array([0, 0, -0.1]), np.array([0, 0, 0.3])), home, p)


def test_land_detector_makes_no_decision_on_a_non_finite_estimate() -> None:
    p = ParamRegistry(COMMANDER_PARAMS)
    det = LandDetector()
    det.update(DT, nav_at(np.array([0, 0, -1.0])), np.zeros(3), p)
    for _ in range(500):
        assert not det.update(DT, nav_at(np.array([0, 0, np.nan])), np.zeros(3), p)
    assert not det.landed
