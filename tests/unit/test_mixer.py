"""The coaxial mixer, judged on the rotor physics of docs/reference.md (thrust k_T*Omega^2, drag
torque k_M*Omega^2, Omega = command * Omega_max)."""

from __future__ import annotations

import pytest

from autopilot.control import COAX_MIXER_PARAMS, CoaxMixer, ControlDemand
from autopilot.params import ParamRegistry
from flightcore.constants import STANDARD_GRAVITY_MPS2

pytestmark = pytest.mark.unit

OMEGA_MAX = 320.0
KT_U, KT_L = 2.26e-5, 3.15e-5
KM_U, KM_L = 9.97e-7, 8.97e-7
WEIGHT_N = 0.302 * STANDARD_GRAVITY_MPS2


def thrust_and_yaw(mu: float, ml: float) -> tuple[float, float]:
    wu, wl = mu * OMEGA_MAX, ml * OMEGA_MAX
    return KT_U * wu**2 + KT_L * wl**2, KM_L * wl**2 - KM_U * wu**2


@pytest.fixture
def mixer() -> CoaxMixer:
    return CoaxMixer(ParamRegistry([COAX_MIXER_PARAMS]))


def test_hover_command_gives_hover_thrust_and_no_yaw_torque(mixer: CoaxMixer) -> None:
    res = mixer.mix(5, ControlDemand(1.0, 0.0, 0.0, 0.0))
    f = res.frame
    assert f.t_us == 5 and f.armed
    thrust, yaw = thrust_and_yaw(f.motor_upper, f.motor_lower)
    # The defaults are the model's hover trim to 4 digits: thrust within 0.1 % of the weight,
    # yaw torque within 0.2 % of one rotor's hover drag torque (0.05 N m).
    assert thrust == pytest.approx(WEIGHT_N, rel=1e-3)
    assert abs(yaw) < 1e-4
    assert (res.collective_sat, res.yaw_sat) == (0, 0)


def test_collective_scales_thrust_with_zero_yaw_torque(mixer: CoaxMixer) -> None:
    for collective in (0.6, 1.3):
        f = mixer.mix(0, ControlDemand(collective, 0.0, 0.0, 0.0)).frame
        thrust, yaw = thrust_and_yaw(f.motor_upper, f.motor_lower)
        assert thrust == pytest.approx(collective * WEIGHT_N, rel=1e-3)
        assert abs(yaw) < 1e-4 * collective


def test_yaw_differential_keeps_thrust_and_turns_nose_right(mixer: CoaxMixer) -> None:
    hover = mixer.mix(0, ControlDemand(1.0, 0.0, 0.0, 0.0)).frame
    f = mixer.mix(0, ControlDemand(1.0, 0.1, 0.0, 0.0)).frame
    thrust, yaw = thrust_and_yaw(f.motor_upper, f.motor_lower)
    thrust0, _ = thrust_and_yaw(hover.motor_upper, hover.motor_lower)
    assert f.motor_lower > hover.motor_lower and f.motor_upper < hover.motor_upper
    assert thrust == pytest.approx(thrust0, rel=1e-3)
    assert yaw > 5e-3  # positive: nose right
    f_left = mixer.mix(0, ControlDemand(1.0, -0.1, 0.0, 0.0)).frame
    assert thrust_and_yaw(f_left.motor_upper, f_left.motor_lower)[1] < -5e-3


def test_saturation_keeps_thrust_before_yaw(mixer: CoaxMixer) -> None:
    # Collective beyond what the lower rotor can give: clipped, flagged.
    res = mixer.mix(0, ControlDemand(3.0, 0.0, 0.0, 0.0))
    assert res.collective_sat == 1 and res.frame.motor_lower == pytest.approx(1.0)
    # High collective plus a large right-yaw demand: thrust kept, yaw cut to what is left.
    res = mixer.mix(0, ControlDemand(1.6, 0.5, 0.0, 0.0))
    thrust, yaw = thrust_and_yaw(res.frame.motor_upper, res.frame.motor_lower)
    assert res.collective_sat == 0 and res.yaw_sat == 1
    assert thrust == pytest.approx(1.6 * WEIGHT_N, rel=2e-3)
    assert 0.0 < res.yaw < 0.5 and yaw > 0.0
    assert res.frame.motor_lower == pytest.approx(1.0)
    # Low collective with a left-yaw demand: the upper rotor would exceed its range.
    res = mixer.mix(0, ControlDemand(0.5, -3.0, 0.0, 0.0))
    assert res.yaw_sat == -1 and 0.0 <= res.frame.motor_upper <= 1.0
    thrust, _ = thrust_and_yaw(res.frame.motor_upper, res.frame.motor_lower)
    assert thrust == pytest.approx(0.5 * WEIGHT_N, rel=2e-3)


def test_servos_pass_through_and_clip(mixer: CoaxMixer) -> None:
    res = mixer.mix(0, ControlDemand(1.0, 0.0, 0.3, -0.2))
    assert (res.frame.servo_roll, res.frame.servo_pitch) == (0.3, -0.2)
    res = mixer.mix(0, ControlDemand(1.0, 0.0, 1.7, -2.0))
    assert (res.frame.servo_roll, res.frame.servo_pitch) == (1.0, -1.0)
    assert (res.roll_sat, res.pitch_sat) == (1, -1)


def test_lag_matching_keeps_torque_balance_through_spin_up(mixer: CoaxMixer) -> None:
    """From standing rotors to hover: with first-order rotor lags of 0.185 s / 0.115 s, the
    drag-torque imbalance stays small when the faster (lower) rotor's command is lag-matched."""

    def worst_torque(dt_s: float) -> float:
        mixer.stopped(0)
        wu = wl = 0.0
        worst = 0.0
        for k in range(200):
            f = mixer.mix(k, ControlDemand(1.0, 0.0, 0.0, 0.0), dt_s).frame
            for _ in range(10):  # 1 ms rotor integration
                wu += (f.motor_upper * OMEGA_MAX - wu) * 1e-3 / 0.185
                wl += (f.motor_lower * OMEGA_MAX - wl) * 1e-3 / 0.115
            worst = max(worst, abs(KM_L * wl**2 - KM_U * wu**2))
        return worst

    unmatched = worst_torque(0.0)  # dt 0: no filtering
    matched = worst_torque(0.01)
    assert unmatched > 0.01  # N m: a fifth of the hover drag torque, a violent yaw kick
    assert matched < 0.05 * unmatched


def test_bad_input_refused(mixer: CoaxMixer) -> None:
    with pytest.raises(ValueError):
        mixer.mix(0, ControlDemand(float("nan"), 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="MOT_HOVER_U"):
        CoaxMixer({})
