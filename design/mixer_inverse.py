"""The mixers run backwards: the demands (collective, yaw, servo_roll, servo_pitch) that
produced a recorded sequence of actuator frames, as the airframe really got them (after the
mixer's saturation). Identification needs the demands; the flight log holds the actuators and,
in its header, the mixer's parameters, and the mixer is a fixed, known function of them
(autopilot/control/mixers/coax.py), so nothing beyond the log is needed.

Forward (per step): motor_u = h_u sqrt(t (1 - y)), motor_l = h_l sqrt(t (1 + rho y)), then the
faster rotor's command through the lag-matching filter y = r x + (1 - r) L with
L_k = L_{k-1} + a (x_k - L_{k-1}), r = tau_fast / tau_slow, a = 1 - exp(-dt / tau_slow), L = 0
after a reset with the rotors stopped (arming, or an idle step with motors stopped). Backward:
x_k = (y_k - (1 - r)(1 - a) L_{k-1}) / (r + (1 - r) a), then t = (rho S_u + S_l) / (1 + rho)
and y = 1 - S_u / t with S = (motor / hover)^2.

The XCell's (autopilot/control/mixers/xcell.py) is memoryless: collective = main / XC_HOVER_COL,
and the tail is its torque trim at that collective plus half the yaw demand, so
yaw = 2 (tail - trim(collective)). Both are exact while nothing saturates (the mixer's clipping
is what the airframe got, and the model is identified on what it got).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

# The parameters each airframe's inverse reads from the log's header, by CA_AIRFRAME's name.
MIXER_PARAM_NAMES = {
    "coax": ("MOT_HOVER_U", "MOT_HOVER_L", "MOT_UP_SHARE", "MOT_TAU_U", "MOT_TAU_L"),
    "xcell": ("XC_HOVER_COL", "XC_TAIL_HOVER", "XC_TQ_PROFILE"),
}


def demands_of_airframe(
    airframe: str,
    t_us: np.ndarray,
    motor_upper: np.ndarray,
    motor_lower: np.ndarray,
    servo_roll: np.ndarray,
    servo_pitch: np.ndarray,
    params: Mapping[str, float],
) -> np.ndarray:
    """The demands (T, 4) behind the actuators of an airframe's mixer (MIXER_PARAM_NAMES)."""
    if airframe == "xcell":
        return xcell_demands_from_actuators(
            motor_upper, motor_lower, servo_roll, servo_pitch, params
        )
    if airframe == "coax":
        return demands_from_actuators(
            t_us, motor_upper, motor_lower, servo_roll, servo_pitch, params
        )
    raise ValueError(f"no mixer inverse for airframe {airframe!r}")


def xcell_demands_from_actuators(
    main: np.ndarray,
    tail: np.ndarray,
    servo_roll: np.ndarray,
    servo_pitch: np.ndarray,
    params: Mapping[str, float],
) -> np.ndarray:
    """The XCellMixer backwards: demands (T, 4); NaN where the rotor was idle (main 0)."""
    from autopilot.control.mixers.xcell import TAIL_NEUTRAL

    hover, profile = float(params["XC_HOVER_COL"]), float(params["XC_TQ_PROFILE"])
    tail_hover = float(params["XC_TAIL_HOVER"])
    main = np.asarray(main, dtype=float)
    t = main / hover
    torque = profile + (1.0 - profile) * t * np.sqrt(np.maximum(t, 0.0))
    trim = TAIL_NEUTRAL + (tail_hover - TAIL_NEUTRAL) * torque
    yaw = 2.0 * (np.asarray(tail, dtype=float) - trim)
    return _demands(t, yaw, servo_roll, servo_pitch, main <= 0.0)


def _demands(collective, yaw, servo_roll, servo_pitch, idle: np.ndarray) -> np.ndarray:
    """The four demands as (T, 4) columns in DEMAND_NAMES order, NaN in the idle rows."""
    out = np.stack(
        [collective, yaw, np.asarray(servo_roll, float), np.asarray(servo_pitch, float)], axis=-1
    )
    out[idle] = np.nan
    return out


def demands_from_actuators(
    t_us: np.ndarray,
    motor_upper: np.ndarray,
    motor_lower: np.ndarray,
    servo_roll: np.ndarray,
    servo_pitch: np.ndarray,
    params: Mapping[str, float],
) -> np.ndarray:
    """Demands (T, 4) in DEMAND_NAMES order; NaN where the motors were stopped (idle)."""
    hu, hl = float(params["MOT_HOVER_U"]), float(params["MOT_HOVER_L"])
    share = float(params["MOT_UP_SHARE"])
    rho = share / (1.0 - share)
    tau_u, tau_l = float(params["MOT_TAU_U"]), float(params["MOT_TAU_L"])
    mu = np.asarray(motor_upper, dtype=float).copy()
    ml = np.asarray(motor_lower, dtype=float).copy()
    stopped = (mu <= 0.0) & (ml <= 0.0)
    if tau_u != tau_l:
        fast_is_lower = tau_l < tau_u
        tau_fast, tau_slow = (tau_l, tau_u) if fast_is_lower else (tau_u, tau_l)
        r = tau_fast / tau_slow
        filtered = ml if fast_is_lower else mu
        # The mixer's dt is the vehicle's step: the spacing of the records (the first record of
        # a log follows a step the log did not see; the steps are regular).
        t = np.asarray(t_us, dtype=np.int64)
        steps_s = (
            np.diff(t, prepend=t[0] - (int(np.median(np.diff(t))) if len(t) > 1 else 0)) * 1e-6
        )
        state = 0.0
        for k in range(len(filtered)):
            if stopped[k]:
                state = 0.0
                continue
            dt = float(steps_s[k])
            if dt <= 0.0:
                state = filtered[k]  # the mixer passes the command through when dt is 0
                continue
            a = 1.0 - math.exp(-dt / tau_slow)
            x = (filtered[k] - (1.0 - r) * (1.0 - a) * state) / (r + (1.0 - r) * a)
            state += a * (x - state)
            filtered[k] = x
    su, sl = (mu / hu) ** 2, (ml / hl) ** 2
    thrust = (rho * su + sl) / (1.0 + rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(thrust > 0.0, 1.0 - su / thrust, 0.0)
    return _demands(thrust, y, servo_roll, servo_pitch, stopped)
