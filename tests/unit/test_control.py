"""The cascaded PID on the pure-Python coax plant (tests/unit/coax_plant.py), perfect navigation,
controller at 100 Hz; judged in metres and seconds of simulated time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import (
    CONTROL_PARAMS,
    CascadedPid,
    ControlChain,
    Controller,
    baseline_control,
)
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from tests.unit.coax_plant import CoaxParams, CoaxPlant

pytestmark = pytest.mark.unit

DT_S = 0.01


def fly(
    plant: CoaxPlant, ctl: ControlChain, setpoint_at, duration_s: float
) -> dict[str, np.ndarray]:
    """Run the loop; setpoint_at(t_s) gives the setpoint. Returns time series (t, pos, vel,
    euler, actuators) sampled at the control rate."""
    n = round(duration_s / DT_S)
    out: dict[str, list] = {k: [] for k in ("t", "pos", "vel", "euler", "act")}
    for k in range(n):
        t = k * DT_S
        nav = plant.nav_state()
        act = ctl.update(setpoint_at(t), nav, DT_S)
        assert act.t_us == nav.t_us and act.armed
        plant.step(act, DT_S)
        out["t"].append(t)
        out["pos"].append(plant.pos.copy())
        out["vel"].append(plant.vel.copy())
        out["euler"].append(nav.euler_rad)
        out["act"].append((act.motor_upper, act.motor_lower, act.servo_roll, act.servo_pitch))
    return {k: np.array(v) for k, v in out.items()}


def window(log: dict[str, np.ndarray], key: str, t0: float, t1: float) -> np.ndarray:
    sel = (log["t"] >= t0) & (log["t"] < t1)
    return log[key][sel]


@pytest.fixture
def registry() -> ParamRegistry:
    return ParamRegistry(CONTROL_PARAMS)


def imperfect_airframe() -> CoaxParams:
    """5 % heavier, 3 % weaker lower rotor, servo trims off by 4 % / -3 % of full tilt: the
    integrators must find the real trim."""
    return CoaxParams(
        mass_kg=0.302 * 1.05,
        kt_lower=3.15e-5 * 0.97,
        servo_roll_offset=0.04,
        servo_pitch_offset=-0.03,
    )


def test_is_a_controller(registry: ParamRegistry) -> None:
    assert isinstance(CascadedPid(registry), Controller)


def test_hover_hold_on_an_imperfect_airframe(registry: ParamRegistry) -> None:
    target = np.array([1.0, -2.0, -1.5])
    plant = CoaxPlant(imperfect_airframe(), pos_ned_m=target, yaw_rad=0.5)
    ctl = baseline_control(registry)
    sp = Setpoint(pos_ned_m=target, yaw_rad=0.5)
    log = fly(plant, ctl, lambda t: sp, 20.0)
    err = np.linalg.norm(window(log, "pos", 8.0, 20.0) - target, axis=1)
    assert err.max() < 0.02, err.max()
    yaw_err = np.abs(window(log, "euler", 8.0, 20.0)[:, 2] - 0.5)
    assert yaw_err.max() < math.radians(1.0)
    # The trim was found by the integrators, not hard-wired: servos away from zero.
    servo = window(log, "act", 15.0, 20.0)[:, 2:]
    assert abs(servo[:, 0].mean()) > 0.02 and abs(servo[:, 1].mean()) > 0.015


def test_position_step_settles_without_large_overshoot(registry: ParamRegistry) -> None:
    start = np.array([0.0, 0.0, -1.5])
    goal = start + np.array([5.33, 0.0, 0.0])  # the paper's mean waypoint spacing
    plant = CoaxPlant(imperfect_airframe(), pos_ned_m=start)
    ctl = baseline_control(registry)
    log = fly(
        plant, ctl, lambda t: Setpoint(pos_ned_m=start if t < 3.0 else goal, yaw_rad=0.0), 30.0
    )
    x = log["pos"][:, 0]
    overshoot = x.max() - goal[0]
    assert overshoot < 0.2 * 5.33, overshoot
    after = log["t"] >= 3.0
    dist = np.linalg.norm(log["pos"] - goal, axis=1)
    reached = log["t"][after & (dist < 0.305)]
    assert reached.size and reached[0] - 3.0 < 12.0, "not within 0.305 m of the goal in 12 s"
    assert dist[log["t"] >= 23.0].max() < 0.05
    # Altitude held through the manoeuvre.
    assert np.abs(log["pos"][after, 2] - goal[2]).max() < 0.1
    # Speed limit respected (with a small margin for the loop's transient).
    assert np.linalg.norm(log["vel"][:, :2], axis=1).max() < registry["MPC_XY_VEL_MAX"] + 0.1


def test_velocity_steps_are_tracked(registry: ParamRegistry) -> None:
    plant = CoaxPlant(imperfect_airframe(), pos_ned_m=(0.0, 0.0, -2.0))
    ctl = baseline_control(registry)
    steps = [
        (0.0, np.array([0.5, 0.0, 0.0])),
        (8.0, np.array([0.0, -0.5, 0.0])),
        (16.0, np.array([0.3, 0.3, -0.4])),  # climbing diagonally
        (24.0, np.array([0.0, 0.0, 0.3])),  # descending
    ]

    def setpoint_at(t: float) -> Setpoint:
        vel = [v for t0, v in steps if t >= t0][-1]
        return Setpoint(vel_ned_mps=vel, yaw_rad=0.0)

    log = fly(plant, ctl, setpoint_at, 32.0)
    for t0, v in steps:
        measured = window(log, "vel", t0 + 4.0, t0 + 8.0)
        assert np.abs(measured - v).max() < 0.05, (t0, np.abs(measured - v).max(axis=0))


def test_yaw_step_with_position_hold(registry: ParamRegistry) -> None:
    target = np.array([0.0, 0.0, -1.5])
    plant = CoaxPlant(pos_ned_m=target)
    ctl = baseline_control(registry)
    log = fly(plant, ctl, lambda t: Setpoint(pos_ned_m=target, yaw_rad=0.0 if t < 1 else 2.0), 8.0)
    yaw = window(log, "euler", 5.0, 8.0)[:, 2]
    assert np.abs(yaw - 2.0).max() < math.radians(2.0)
    assert np.linalg.norm(log["pos"] - target, axis=1).max() < 0.1


def test_altitude_hold_with_stick_attitude(registry: ParamRegistry) -> None:
    # The commander's ALTCTL setpoint: NaN horizontal position, attitude from the sticks.
    plant = CoaxPlant(pos_ned_m=(0.0, 0.0, -1.5))
    ctl = baseline_control(registry)
    sp = Setpoint(
        pos_ned_m=np.array([math.nan, math.nan, -1.5]),
        vel_ned_mps=np.array([math.nan, math.nan, 0.0]),
        roll_rad=math.radians(3.0),
        pitch_rad=0.0,
        yaw_rad=0.0,
    )
    log = fly(plant, ctl, lambda t: sp, 4.0)
    assert np.abs(log["pos"][:, 2] + 1.5).max() < 0.1
    assert log["vel"][-1, 1] > 0.1  # rolled right: drifting east


def test_manual_attitude_signs_and_thrust(registry: ParamRegistry) -> None:
    ctl = baseline_control(registry)
    nav = CoaxPlant(pos_ned_m=(0.0, 0.0, -1.0)).nav_state()
    act = ctl.update(
        Setpoint(roll_rad=0.2, pitch_rad=-0.1, thrust_frac=0.5, yaw_rate_radps=0.5), nav, DT_S
    )
    assert act.servo_roll > 0.0 and act.servo_pitch < 0.0
    assert act.motor_lower > act.motor_upper  # right yaw rate asks more of the lower rotor
    full = ctl.update(Setpoint(roll_rad=0.0, pitch_rad=0.0, thrust_frac=1.0), nav, DT_S)
    low = ctl.update(Setpoint(roll_rad=0.0, pitch_rad=0.0, thrust_frac=0.0), nav, DT_S)
    assert full.motor_lower > act.motor_lower > low.motor_lower


def test_idle_stops_motors_and_resets_integrators(registry: ParamRegistry) -> None:
    plant = CoaxPlant(imperfect_airframe(), pos_ned_m=(0.0, 0.0, -1.5))
    ctl = baseline_control(registry)
    sp = Setpoint(pos_ned_m=np.array([0.0, 0.0, -1.5]), yaw_rad=0.0)
    fly(plant, ctl, lambda t: sp, 5.0)
    nav = plant.nav_state()
    idle = ctl.update(Setpoint(idle=True), nav, DT_S)
    assert (idle.motor_upper, idle.motor_lower, idle.servo_roll, idle.servo_pitch) == (0, 0, 0, 0)
    assert idle.t_us == nav.t_us
    # After the reset a fresh controller and this one answer the same.
    fresh = baseline_control(registry)
    fresh.update(Setpoint(idle=True), nav, DT_S)
    a, b = ctl.update(sp, nav, DT_S), fresh.update(sp, nav, DT_S)
    assert a == b


def test_reset_means_rotors_at_rest(registry: ParamRegistry) -> None:
    # On arming the runtime resets the controller: the faster (lower) rotor's first command is
    # then lag-matched from rest, while a fresh controller assumes settled rotors.
    nav = CoaxPlant(pos_ned_m=(0.0, 0.0, -1.0)).nav_state()
    sp = Setpoint(pos_ned_m=np.array([0.0, 0.0, -1.0]), yaw_rad=0.0)
    fresh = baseline_control(registry).update(sp, nav, DT_S)
    armed = baseline_control(registry)
    armed.reset()
    first = armed.update(sp, nav, DT_S)
    assert first.motor_upper == pytest.approx(fresh.motor_upper)
    assert first.motor_lower < 0.7 * fresh.motor_lower


def test_parameter_change_applies_through_revision(registry: ParamRegistry) -> None:
    plant = CoaxPlant(pos_ned_m=(0.0, 0.0, -1.5))
    ctl = baseline_control(registry)
    registry.set("MPC_XY_VEL_MAX", 0.3)
    goal = np.array([5.0, 0.0, -1.5])
    log = fly(plant, ctl, lambda t: Setpoint(pos_ned_m=goal, yaw_rad=0.0), 8.0)
    speed = np.linalg.norm(log["vel"][:, :2], axis=1)
    assert 0.25 < speed.max() < 0.36


def test_bad_input_refused(registry: ParamRegistry) -> None:
    ctl = baseline_control(registry)
    nav = CoaxPlant().nav_state()
    for dt in (0.0, -0.01, math.nan):
        with pytest.raises(ValueError):
            ctl.update(Setpoint(idle=True), nav, dt)
    with pytest.raises(ValueError, match="MPC_XY_P"):
        baseline_control({})
    with pytest.raises(ValueError, match="pos_ned_m"):
        ctl.update(Setpoint(pos_ned_m=np.zeros(2)), nav, DT_S)
    bad_nav = CoaxPlant().nav_state()
    bad_nav.vel_ned_mps[1] = math.nan
    with pytest.raises(ValueError, match="vel_ned_mps"):
        ctl.update(Setpoint(pos_ned_m=np.zeros(3)), bad_nav, DT_S)
    # Refused calls changed nothing: the controller answers as a fresh one does.
    sp = Setpoint(pos_ned_m=np.array([1.0, 0.0, -1.0]), yaw_rad=0.0)
    assert ctl.update(sp, nav, DT_S) == baseline_control(registry).update(sp, nav, DT_S)


def test_heading_held_when_no_yaw_is_asked(registry: ParamRegistry) -> None:
    plant = CoaxPlant(pos_ned_m=(0.0, 0.0, -1.5), yaw_rad=1.0)
    ctl = baseline_control(registry)
    sp = Setpoint(pos_ned_m=np.array([0.0, 2.0, -1.5]))  # no yaw, no yaw rate
    log = fly(plant, ctl, lambda t: sp, 10.0)
    assert np.abs(log["euler"][:, 2] - 1.0).max() < math.radians(2.0)
