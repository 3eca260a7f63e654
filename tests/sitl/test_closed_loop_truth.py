"""The baseline controller flying the JSBSim coax model in-process on truth-derived navigation.

No sockets: the JSBSim airframe (sitl.airframe, 400 Hz physics) and the cascaded PID (100 Hz, the
HAL frame rate) on one simulated clock. Judged in metres on simulated time. The airframes are the
nominal model and seeded per-airframe variations (motor, thrust, torque constants, servo trims,
payload), all flown with the default parameters: the controller does not know which airframe it
flies. The last test closes the same loop through the navigation filter instead of truth (sensor
models of sitl.sensors, simulated mocap), to show what estimation costs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import CONTROL_PARAMS, baseline_control
from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
from autopilot.hal.frames import ActuatorFrame
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from flightcore.rotation import quat_conjugate, quat_multiply, quat_to_euler, rotvec_from_quat
from sitl.airframe import Airframe, hover_trim
from sitl.mocap.simulated import MocapConfig, SimulatedMocap
from sitl.sensors.config import SensorConfig
from sitl.sensors.suite import SensorSuite
from sitl.truth import perfect_nav
from sitl.variation import AirframeVariation

pytestmark = pytest.mark.sitl

CONTROL_DT_S = 0.01
HOVER_Z_M = -1.5  # CG 1.5 m above the arena floor
WAYPOINT_SPACING_M = 5.33  # the paper's mean waypoint spacing (17.5 ft)
VISIT_RADIUS_M = 0.305  # a waypoint counts as visited within 1 ft


def fly(airframe: Airframe, setpoint_at, duration_s: float) -> dict[str, np.ndarray]:
    """Close the loop for duration_s; setpoint_at(t_s) gives the setpoint. Returns t (s),
    pos (m, NED), euler (rad) after each control step."""
    ctl = baseline_control(ParamRegistry(CONTROL_PARAMS))
    physics_steps = round(CONTROL_DT_S / airframe.physics_dt_s)
    t, pos, euler = [], [], []
    for k in range(round(duration_s / CONTROL_DT_S)):
        nav = perfect_nav(airframe.truth())
        airframe.set_actuators(ctl.update(setpoint_at(k * CONTROL_DT_S), nav, CONTROL_DT_S))
        airframe.step(physics_steps)
        truth = airframe.truth()
        t.append(truth.t_us * 1e-6)
        pos.append(truth.pos_ned_m)
        euler.append(quat_to_euler(truth.q_ned_frd))
    return {"t": np.array(t), "pos": np.array(pos), "euler": np.array(euler)}


def variation(seed: int) -> AirframeVariation | None:
    return None if seed == 0 else AirframeVariation.sample(seed)


def test_default_hover_trim_matches_the_model() -> None:
    trim = hover_trim()
    registry = ParamRegistry(CONTROL_PARAMS)
    assert registry["MOT_HOVER_U"] == pytest.approx(trim["motor_upper"], abs=5e-4)
    assert registry["MOT_HOVER_L"] == pytest.approx(trim["motor_lower"], abs=5e-4)
    share = 2.26e-5 * trim["omega_upper_radps"] ** 2 / trim["weight_n"]
    assert registry["MOT_UP_SHARE"] == pytest.approx(share, abs=5e-4)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_take_off_and_hover_at_1_5_m(seed: int) -> None:
    # From the floor, motors stopped, straight to a hover setpoint 1.5 m up.
    airframe = Airframe("coax", variation=variation(seed), pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=0.3)
    goal = np.array([0.0, 0.0, HOVER_Z_M])

    def setpoint_at(t: float) -> Setpoint:
        return Setpoint(idle=True) if t < 0.5 else Setpoint(pos_ned_m=goal, yaw_rad=0.3)

    log = fly(airframe, setpoint_at, 16.0)
    judged = log["t"] >= 6.0  # 10 s of hover after the climb
    err = np.linalg.norm(log["pos"][judged] - goal, axis=1)
    assert err.max() < 0.1, f"hover error up to {err.max():.3f} m"
    yaw_err = np.abs(np.remainder(log["euler"][judged, 2] - 0.3 + math.pi, 2 * math.pi) - math.pi)
    assert yaw_err.max() < math.radians(3.0)
    # The spin-up must not spin the fuselage round (rotor-lag matching in the mixer).
    yaw_all = np.abs(np.remainder(log["euler"][:, 2] - 0.3 + math.pi, 2 * math.pi) - math.pi)
    assert yaw_all.max() < math.radians(10.0)


@pytest.mark.parametrize("seed", [0, 3])
def test_position_step_of_one_waypoint_spacing(seed: int) -> None:
    start = np.array([0.0, 0.0, HOVER_Z_M])
    goal = start + WAYPOINT_SPACING_M * np.array([math.cos(0.6), math.sin(0.6), 0.0])
    airframe = Airframe("coax", variation=variation(seed), pos_ned_m=(0.0, 0.0, 0.0))

    def setpoint_at(t: float) -> Setpoint:
        if t < 0.5:
            return Setpoint(idle=True)
        return Setpoint(pos_ned_m=start if t < 8.0 else goal, yaw_rad=0.0)

    log = fly(airframe, setpoint_at, 26.0)
    dist = np.linalg.norm(log["pos"] - goal, axis=1)
    after = log["t"] >= 8.0
    inside = after & (dist < VISIT_RADIUS_M)
    assert inside.any(), f"closest approach {dist[after].min():.3f} m"
    t_reach = log["t"][inside][0] - 8.0
    assert t_reach < 12.0, f"reached after {t_reach:.1f} s"
    # Once reached it stays visited, and settles.
    assert dist[log["t"] >= log["t"][inside][0]].max() < VISIT_RADIUS_M
    assert dist[log["t"] >= 22.0].max() < 0.05
    # Altitude held through the move.
    assert np.abs(log["pos"][after, 2] - HOVER_Z_M).max() < 0.1


def test_position_hold_in_a_steady_wind() -> None:
    # 0.6 m/s from the south-west, most of what the cyclic can hold against on this airframe
    # (rotor ram drag above the CG must be balanced by the cyclic moment: about 0.9 m/s).
    trim = hover_trim()
    spun = ActuatorFrame(0, trim["motor_upper"], trim["motor_lower"], 0.0, 0.0, armed=True)
    airframe = Airframe(
        "coax", pos_ned_m=(0.0, 0.0, -1.4), initial_actuators=spun, wind_ned_mps=(0.36, 0.48, 0.0)
    )
    goal = np.array([0.0, 0.0, HOVER_Z_M])
    log = fly(airframe, lambda t: Setpoint(pos_ned_m=goal, yaw_rad=0.0), 25.0)
    err = np.linalg.norm(log["pos"] - goal, axis=1)
    assert err.max() < 0.1
    assert err[log["t"] >= 15.0].max() < 0.03  # the integrators take the wind out


@pytest.mark.parametrize("preset", ["mpu6000", "memsense"])
def test_hover_and_step_on_the_estimate(preset: str) -> None:
    """Sensors -> NavigationFilter -> CascadedPid -> JSBSim: on the ground until the filter is
    aligned and healthy, then take-off, 8 s of hover at 1.5 m, and a 5.33 m step."""
    seed = 7
    registry = ParamRegistry((*ESTIMATION_PARAMS, *CONTROL_PARAMS))
    nav_filter, ctl = NavigationFilter(registry), baseline_control(registry)
    airframe = Airframe("coax", variation=variation(seed), pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=0.4)
    sensors = SensorSuite(SensorConfig.preset(preset), seed=seed, frame_hz=1 / CONTROL_DT_S)
    mocap = SimulatedMocap(MocapConfig(), seed=seed)
    start = np.array([0.0, 0.0, HOVER_Z_M])
    goal = start + WAYPOINT_SPACING_M * np.array([math.cos(0.6), math.sin(0.6), 0.0])
    physics_steps = round(CONTROL_DT_S / airframe.physics_dt_s)
    t_takeoff = None
    t, pos, est_err_m, att_err_rad = [], [], [], []
    for k in range(round(30.0 / CONTROL_DT_S)):
        truth = airframe.truth()
        frame = sensors.sample(truth, k)
        mocap.observe(truth.t_us, {1: truth})
        nav_filter.predict(frame.t_us, frame.gyro_frd_radps, frame.accel_frd_mps2)
        for sample in mocap.poll(truth.t_us):
            nav_filter.update_mocap(sample.capture_t_us, sample.pos_ned_m, sample.q_ned_frd)
        if frame.mag_frd_gauss is not None:
            nav_filter.update_mag(frame.t_us, frame.mag_frd_gauss)
        if frame.sonar_range_m is not None:
            nav_filter.update_sonar(frame.t_us, frame.sonar_range_m)
        nav = nav_filter.nav_state()
        t_s = k * CONTROL_DT_S
        if t_takeoff is None and nav.health.healthy:
            t_takeoff = t_s
        if t_takeoff is None:
            sp = Setpoint(idle=True)
        else:
            sp = Setpoint(pos_ned_m=start if t_s < t_takeoff + 10.0 else goal, yaw_rad=0.4)
        airframe.set_actuators(ctl.update(sp, nav, CONTROL_DT_S))
        airframe.step(physics_steps)
        t.append(t_s)
        pos.append(truth.pos_ned_m)
        if nav_filter.aligned:
            est_err_m.append(float(np.linalg.norm(nav.pos_ned_m - truth.pos_ned_m)))
            dq = quat_multiply(quat_conjugate(truth.q_ned_frd), nav.q_ned_frd)
            att_err_rad.append(float(np.linalg.norm(rotvec_from_quat(dq))))
    assert t_takeoff is not None and t_takeoff < 5.0, "filter never became healthy on the ground"
    t_arr, pos_arr = np.array(t), np.array(pos)
    hover = (t_arr >= t_takeoff + 2.0) & (t_arr < t_takeoff + 10.0)
    assert np.linalg.norm(pos_arr[hover] - start, axis=1).max() < 0.1
    dist = np.linalg.norm(pos_arr - goal, axis=1)
    after = t_arr >= t_takeoff + 10.0
    inside = after & (dist < VISIT_RADIUS_M)
    assert inside.any() and t_arr[inside][0] - (t_takeoff + 10.0) < 12.0
    assert dist[t_arr >= t_arr[inside][0]].max() < VISIT_RADIUS_M
    # The estimate itself: mm-level position (mocap), attitude within a few degrees (tilt is
    # observable only through the accelerometer bias and mocap position).
    assert max(est_err_m) < 0.02
    assert math.degrees(max(att_err_rad[round(2.0 / CONTROL_DT_S) :])) < 3.0
