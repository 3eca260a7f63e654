"""The baseline controller flying the JSBSim coax model in-process on truth-derived navigation.

No estimator, no sockets: the JSBSim airframe (sitl.airframe, 400 Hz physics) and the cascaded PID
(100 Hz, the HAL frame rate) on one simulated clock. Judged in metres on simulated time. The
airframes are the nominal model and seeded per-airframe variations (motor, thrust, torque
constants, servo trims, payload), all flown with the default parameters: the controller does not
know which airframe it flies.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import CONTROL_PARAMS, CascadedPid
from autopilot.nav_state import EstimatorHealth, NavState
from autopilot.params import ParamRegistry
from autopilot.rotation import quat_to_euler
from autopilot.setpoint import Setpoint
from sitl.airframe import Airframe, hover_trim
from sitl.truth import TruthState
from sitl.variation import AirframeVariation

pytestmark = pytest.mark.sitl

CONTROL_DT_S = 0.01
HOVER_Z_M = -1.5  # CG 1.5 m above the arena floor
WAYPOINT_SPACING_M = 5.33  # the paper's mean waypoint spacing (17.5 ft)
VISIT_RADIUS_M = 0.305  # a waypoint counts as visited within 1 ft


def nav_from_truth(truth: TruthState) -> NavState:
    return NavState(
        t_us=truth.t_us,
        pos_ned_m=truth.pos_ned_m,
        vel_ned_mps=truth.vel_ned_mps,
        q_ned_frd=truth.q_ned_frd,
        euler_rad=quat_to_euler(truth.q_ned_frd),
        omega_frd_radps=truth.omega_frd_radps,
        health=EstimatorHealth(converged=True, healthy=True, mocap_age_s=0.0),
    )


def fly(airframe: Airframe, setpoint_at, duration_s: float) -> dict[str, np.ndarray]:
    """Close the loop for duration_s; setpoint_at(t_s) gives the setpoint. Returns t (s),
    pos (m, NED), euler (rad) after each control step."""
    ctl = CascadedPid(ParamRegistry(CONTROL_PARAMS))
    physics_steps = round(CONTROL_DT_S / airframe.physics_dt_s)
    t, pos, euler = [], [], []
    for k in range(round(duration_s / CONTROL_DT_S)):
        nav = nav_from_truth(airframe.truth())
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
