"""Pure parts of data collection: the mixer inverse recovers the demands from the actuators the
real CoaxMixer produced, and the excitation plan stays within its amplitudes and windows."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control import MIXER_PARAMS, CoaxMixer, ControlDemand
from autopilot.params import ParamRegistry
from design.excitation import ExcitationPlan
from design.mixer_inverse import demands_from_actuators, demands_of_airframe

pytestmark = pytest.mark.unit


def test_the_mixer_inverse_recovers_the_demands() -> None:
    params = ParamRegistry(MIXER_PARAMS)
    mixer = CoaxMixer(params)
    mixer.reset(rotors_stopped=True)  # as on arming
    rng = np.random.default_rng(0)
    n = 400
    demand = np.column_stack(
        [
            1.0 + 0.1 * np.sin(np.arange(n) / 13.0) + 0.02 * rng.standard_normal(n),
            0.05 * rng.standard_normal(n),
            0.1 * rng.standard_normal(n),
            0.1 * rng.standard_normal(n),
        ]
    )
    t_us = 1_000_000 + 10_000 * np.arange(n)
    frames = [
        mixer.mix(int(t), ControlDemand(*d), 0.01).frame for t, d in zip(t_us, demand, strict=True)
    ]
    # An idle step in the middle (motors stopped): the filter restarts from standing rotors.
    idle = 200
    mixer.stopped(int(t_us[idle]))
    frames[idle] = mixer.stopped(int(t_us[idle]))
    for k in range(idle + 1, n):
        frames[k] = mixer.mix(int(t_us[k]), ControlDemand(*demand[k]), 0.01).frame

    def col(name: str) -> np.ndarray:
        return np.array([getattr(f, name) for f in frames])

    back = demands_from_actuators(
        t_us, col("motor_upper"), col("motor_lower"), col("servo_roll"), col("servo_pitch"), params
    )
    assert np.all(np.isnan(back[idle]))
    keep = np.arange(n) != idle
    np.testing.assert_allclose(back[keep], demand[keep], atol=1e-9)


def test_the_xcell_mixer_inverse_recovers_the_demands() -> None:
    """The real XCellMixer forward, the inverse back: exact where nothing saturates; NaN where
    the rotor idles; an unknown airframe is refused."""
    from autopilot.control import XCellMixer

    params = ParamRegistry(MIXER_PARAMS)
    mixer = XCellMixer(params)
    rng = np.random.default_rng(1)
    n = 300
    demand = np.column_stack(
        [
            1.0 + 0.2 * np.sin(np.arange(n) / 9.0) + 0.05 * rng.standard_normal(n),
            0.1 * rng.standard_normal(n),
            0.2 * rng.standard_normal(n),
            0.2 * rng.standard_normal(n),
        ]
    )
    t_us = 1_000_000 + 10_000 * np.arange(n)
    mixed = [mixer.mix(int(t), ControlDemand(*d), 0.01) for t, d in zip(t_us, demand, strict=True)]
    sat = [(m.collective_sat, m.yaw_sat, m.roll_sat, m.pitch_sat) for m in mixed]
    assert not np.any(sat)  # inside the mixer's range throughout
    frames = [m.frame for m in mixed]
    idle = 150
    frames[idle] = mixer.stopped(int(t_us[idle]))

    def col(name: str) -> np.ndarray:
        return np.array([getattr(f, name) for f in frames])

    back = demands_of_airframe(
        "xcell", t_us, col("motor_upper"), col("motor_lower"), col("servo_roll"),
        col("servo_pitch"), params,
    )  # fmt: skip
    assert np.all(np.isnan(back[idle]))
    keep = np.arange(n) != idle
    np.testing.assert_allclose(back[keep], demand[keep], atol=1e-9)
    with pytest.raises(ValueError, match="airframe"):
        demands_of_airframe("blimp", t_us, *(col("motor_upper"),) * 4, params)


def test_excitation_plan_windows_and_amplitudes() -> None:
    plan = ExcitationPlan(start_s=10.0, seed=3)
    t = np.arange(0.0, plan.end_s + 2.0, 0.01)
    off = np.array([plan.offset(x) for x in t])
    assert np.all(off[t < 10.0] == 0.0) and np.all(off[t >= plan.end_s] == 0.0)
    for axis in range(4):
        window = (t >= 10.0 + 12.0 * axis) & (t < 10.0 + 12.0 * (axis + 1))
        others = [a for a in range(4) if a != axis]
        assert np.all(off[window][:, others] == 0.0)  # one axis at a time
        assert np.abs(off[window, axis]).max() == pytest.approx(plan.amplitude[axis])
    joint = t >= 10.0 + 48.0
    corr = np.corrcoef(off[joint].T)
    assert np.abs(corr[np.triu_indices(4, 1)]).max() < 0.2  # independent multisines
