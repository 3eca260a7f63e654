"""The XCell-60-class single-rotor airframe: trim, control signs, and flyable by a simple loop.

Figures from Gavrilets' X-Cell 60 SE (docs/reference.md): 8.2 kg, rotor speed 167 rad/s. The model
maps the coax's actuator channels onto collective, tail rotor and cyclic
(sitl/aircraft/xcell/README.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.hal import ActuatorFrame
from flightcore.rotation import quat_to_euler
from sitl.airframe import Airframe, hover_trim
from sitl.truth import TruthState

pytestmark = pytest.mark.unit

G_MPS2 = 9.8084  # what the model feels at the arena (WGS-84 less the centrifugal part)


@pytest.fixture(scope="module")
def trim() -> dict:
    return hover_trim("xcell")


def frame(trim: dict, **changes: float) -> ActuatorFrame:
    values = {k: trim[k] for k in ("motor_upper", "motor_lower", "servo_roll", "servo_pitch")}
    values.update(changes)
    return ActuatorFrame(0, armed=True, **values)


def hovering(trim: dict, model: str = "xcell", **kwargs) -> Airframe:
    return Airframe(
        model,
        pos_ned_m=(0.0, 0.0, -2.0),
        roll_rad=trim["roll_rad"],
        pitch_rad=trim["pitch_rad"],
        initial_actuators=frame(trim),
        **kwargs,
    )


def pd_hover(t: TruthState, trim: dict, target_ned_m: np.ndarray) -> ActuatorFrame:
    """A small cascaded PD loop on truth: position -> attitude -> cyclic, altitude ->
    collective, heading -> tail rotor. Gains from the model's moment and force per unit
    command, for roughly 1 rad/s position, 2 rad/s altitude, 6 rad/s attitude and 4 rad/s
    heading bandwidths."""
    roll, pitch, yaw = quat_to_euler(t.q_ned_frd)
    r = t.omega_frd_radps[2]  # roll/pitch rate damping comes from the rotor's flapping
    err = target_ned_m - t.pos_ned_m
    v = t.vel_ned_mps
    a_n = 1.0 * err[0] - 1.6 * v[0]
    a_e = 1.0 * err[1] - 1.6 * v[1]
    a_fwd = math.cos(yaw) * a_n + math.sin(yaw) * a_e
    a_right = -math.sin(yaw) * a_n + math.cos(yaw) * a_e
    pitch_ref = trim["pitch_rad"] + max(-0.3, min(0.3, -a_fwd / G_MPS2))
    roll_ref = trim["roll_rad"] + max(-0.3, min(0.3, a_right / G_MPS2))
    servo_roll = trim["servo_roll"] + 0.64 * (roll_ref - roll)
    servo_pitch = trim["servo_pitch"] + 1.2 * (pitch_ref - pitch)
    collective = trim["motor_upper"] + (33.0 * -err[2] + 16.0 * v[2]) / 170.0
    tail = trim["motor_lower"] + (4.5 * -yaw - 1.4 * r) / 45.5
    return ActuatorFrame(t.t_us, collective, tail, servo_roll, servo_pitch, armed=True)


def test_hover_trim(trim: dict) -> None:
    assert trim["residual_n"] < 1e-6
    assert trim["weight_n"] == pytest.approx(8.2 * G_MPS2, rel=1e-3)
    assert trim["omega_upper_radps"] == pytest.approx(167.0, rel=1e-6)
    assert 0.3 < trim["motor_upper"] < 0.7
    # The tail rotor carries the main rotor's torque, so it trims above its neutral 0.5, and
    # its sideways push makes the helicopter hang rolled a few degrees to the right.
    assert 0.55 < trim["motor_lower"] < 0.8
    assert math.radians(1.0) < trim["roll_rad"] < math.radians(8.0)
    assert abs(trim["pitch_rad"]) < 1e-6


def test_trimmed_hover_holds_for_a_few_seconds(trim: dict) -> None:
    af = hovering(trim)
    start = af.truth()
    af.set_actuators(frame(trim))
    af.step(round(2.0 / af.physics_dt_s))
    end = af.truth()
    assert np.linalg.norm(end.pos_ned_m - start.pos_ned_m) < 0.01
    assert np.max(np.abs(end.omega_frd_radps)) < 1e-3


@pytest.mark.parametrize("delta", [+0.05, -0.05])
def test_tail_rotor_yaws_like_the_coax_lower_rotor(trim: dict, delta: float) -> None:
    af = hovering(trim)
    af.set_actuators(frame(trim, motor_lower=trim["motor_lower"] + delta))
    af.step(round(0.3 / af.physics_dt_s))
    assert np.sign(af.truth().omega_frd_radps[2]) == np.sign(delta)


@pytest.mark.parametrize(("servo", "axis"), [("servo_roll", 0), ("servo_pitch", 1)])
def test_cyclic_signs(trim: dict, servo: str, axis: int) -> None:
    af = hovering(trim)
    af.set_actuators(frame(trim, **{servo: trim[servo] + 0.1}))
    af.step(round(0.2 / af.physics_dt_s))
    t = af.truth()
    assert t.omega_frd_radps[axis] > 0.05
    tilt = quat_to_euler(t.q_ned_frd)[axis] - (trim["roll_rad"], trim["pitch_rad"])[axis]
    assert tilt > math.radians(0.5)


def test_much_less_stable_than_the_coax(trim: dict) -> None:
    """The same pitch-rate kick, no control: the coax's flybar brings it back to level and it
    stays put; the XCell (blow-back speed stability, no attitude restoring moment) swings into
    the slow pitch/surge oscillation of a single-rotor hover and wanders a metre and more."""
    kick = (0.0, 0.3, 0.0)
    coax_trim = hover_trim("coax")
    results = {}
    for model, tr in (("coax", coax_trim), ("xcell", trim)):
        af = hovering(tr, model, initial_omega_frd_radps=kick)
        start = af.truth().pos_ned_m
        worst_drift = 0.0
        for _ in range(80):
            af.step(round(0.1 / af.physics_dt_s))
            t = af.truth()
            worst_drift = max(worst_drift, float(np.linalg.norm(t.pos_ned_m - start)))
        pitch_end = quat_to_euler(t.q_ned_frd)[1] - tr["pitch_rad"]
        results[model] = (worst_drift, abs(pitch_end))
    coax_drift, coax_pitch = results["coax"]
    xcell_drift, _ = results["xcell"]
    assert coax_drift < 0.05 and coax_pitch < math.radians(0.1)
    assert xcell_drift > 1.0
    assert xcell_drift > 20.0 * coax_drift


def test_flyable_by_a_simple_pd_loop(trim: dict) -> None:
    """Kicked in all three axes, a small PD loop on truth keeps it within 0.5 m for 10 s."""
    af = hovering(trim, initial_omega_frd_radps=(0.3, -0.3, 0.2))
    target = af.truth().pos_ned_m.copy()
    worst = 0.0
    for _ in range(round(10.0 / af.physics_dt_s)):
        t = af.truth()
        worst = max(worst, float(np.linalg.norm(t.pos_ned_m - target)))
        af.set_actuators(pd_hover(t, trim, target))
        af.step()
    end = af.truth()
    assert end.t_us == 10_000_000
    assert worst < 0.5
    assert np.linalg.norm(end.pos_ned_m - target) < 0.1
    assert not end.on_ground


def test_resting_on_the_ground_does_not_drift_and_disarmed_is_quiet() -> None:
    af = Airframe("xcell", pos_ned_m=(2.0, 1.0, 0.0), yaw_rad=-1.0)
    start = af.truth()
    af.set_actuators(ActuatorFrame(0, 0.4, 0.6, 0.2, -0.2, armed=False))
    af.step(round(10.0 / af.physics_dt_s))
    end = af.truth()
    assert start.on_ground and end.on_ground
    assert np.linalg.norm(end.pos_ned_m - start.pos_ned_m) < 2e-4
    assert np.linalg.norm(end.omega_frd_radps) < 1e-4
    assert end.rotor_speed_radps == (0.0, 0.0)
    assert af.property("fcs/rotor/tail-fy-N") == pytest.approx(0.0, abs=1e-9)
