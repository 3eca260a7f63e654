"""The single-rotor mixer against the XCell model's own trim (sitl/aircraft/xcell): its defaults
are the hover trim, its torque feed-forward follows the trim at other weights, its signs and
limits; and the XCell stepped through the control seam (CA_AIRFRAME = xcell) on truth.

Tuning the XCell's gains is the design work's (issue 10); here the baseline coax gains only show
that the stages connect: the loop settles on the model's trim commands."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control import (
    CONTROL_PARAMS,
    XCELL_MIXER_PARAMS,
    ControlDemand,
    XCellMixer,
    baseline_control,
)
from autopilot.control.mixers import airframe
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from sitl.airframe import Airframe, hover_trim
from sitl.truth import perfect_nav
from sitl.variation import AirframeVariation

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def trim() -> dict:
    return hover_trim("xcell")


@pytest.fixture
def mixer() -> XCellMixer:
    return XCellMixer(ParamRegistry([XCELL_MIXER_PARAMS]))


def test_defaults_are_the_models_hover_trim(trim: dict, mixer: XCellMixer) -> None:
    f = mixer.mix(7, ControlDemand(1.0, 0.0, 0.0, 0.0)).frame
    assert f.t_us == 7 and f.armed
    assert f.motor_upper == pytest.approx(trim["motor_upper"], abs=5e-4)
    assert f.motor_lower == pytest.approx(trim["motor_lower"], abs=5e-4)


@pytest.mark.parametrize("payload_kg", [-1.0, 1.64, 3.0])
def test_torque_feed_forward_follows_the_trim_at_other_weights(
    trim: dict, mixer: XCellMixer, payload_kg: float
) -> None:
    other = hover_trim("xcell", AirframeVariation(payload_kg=payload_kg))
    f = mixer.mix(0, ControlDemand(other["weight_n"] / trim["weight_n"], 0.0, 0.0, 0.0)).frame
    # The tail's change from hover is within a tenth of what the trim asks (the rotor leans
    # with its tilt at trim, which the mixer's collective does not see).
    assert f.motor_upper == pytest.approx(other["motor_upper"], abs=3e-3)
    assert abs(f.motor_lower - other["motor_lower"]) < 0.1 * abs(
        other["motor_lower"] - trim["motor_lower"]
    )


def test_signs_limits_and_idle(mixer: XCellMixer) -> None:
    hover = mixer.mix(0, ControlDemand(1.0, 0.0, 0.0, 0.0)).frame
    right = mixer.mix(0, ControlDemand(1.0, 0.2, 0.3, -0.4))
    assert right.frame.motor_lower == pytest.approx(hover.motor_lower + 0.1)  # nose right
    assert (right.frame.servo_roll, right.frame.servo_pitch) == (0.3, -0.4)
    full = mixer.mix(0, ControlDemand(5.0, 3.0, 2.0, -2.0))
    assert full.frame.motor_upper == 1.0 and full.frame.motor_lower == 1.0
    assert (full.collective_sat, full.yaw_sat, full.roll_sat, full.pitch_sat) == (1, 1, 1, -1)
    idle = mixer.stopped(3)
    assert (idle.motor_upper, idle.motor_lower, idle.servo_roll, idle.servo_pitch) == (
        0.0,
        0.5,
        0.0,
        0.0,
    )
    with pytest.raises(ValueError, match="finite"):
        mixer.mix(0, ControlDemand(float("nan"), 0.0, 0.0, 0.0))


def test_the_xcell_steps_through_the_seam(trim: dict) -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    registry.set("CA_AIRFRAME", airframe("xcell").index)
    control = baseline_control(registry)
    af = Airframe("xcell", pos_ned_m=(0.0, 0.0, -3.0), roll_rad=trim["roll_rad"])
    goal = af.truth().pos_ned_m.copy()
    steps = round(0.01 / af.physics_dt_s)
    commands, heights = [], []
    for _ in range(600):
        truth = af.truth()
        act = control.update(Setpoint(pos_ned_m=goal, yaw_rad=0.0), perfect_nav(truth), 0.01)
        af.set_actuators(act)
        af.step(steps)
        commands.append((act.motor_upper, act.motor_lower, act.servo_roll, act.servo_pitch))
        heights.append(-truth.pos_ned_m[2])
    c = np.array(commands)
    assert np.all(np.isfinite(c)) and min(heights) > 0.3  # never down on the floor
    settled = c[-100:].mean(axis=0)  # the last second
    assert settled[0] == pytest.approx(trim["motor_upper"], abs=0.01)
    assert settled[1] == pytest.approx(trim["motor_lower"], abs=0.01)
    assert settled[2] == pytest.approx(trim["servo_roll"], abs=0.02)
