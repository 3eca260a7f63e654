"""The coaxial mixer: collective, yaw and cyclic demands -> two rotor-speed and two servo commands.

Physics (fixed by the airframe, sitl/aircraft/coax): each rotor's thrust is k_T*Omega^2 and its
drag torque k_M*Omega^2; the motor commands are rotor speeds as fractions of Omega_max. At the hover
trim (MOT_HOVER_U, MOT_HOVER_L) the thrust carries the weight and the two drag torques cancel.

- Collective: scaling both rotor speeds by the same factor c scales both thrusts and both torques
  by c^2, so thrust follows the collective ratio t = T / T_hover = c^2 with zero yaw torque:
  motor = MOT_HOVER_x * sqrt(t) (the sqrt mapping of thrust).
- Yaw: a differential y moves the squared speeds as Omega_u^2 ∝ t(1 - y) and
  Omega_l^2 ∝ t(1 + rho*y) with rho = T_u,hover / T_l,hover, which keeps the total thrust at t
  while the yaw torque grows by about t*y*Q_hover*(1 + rho); y > 0 speeds the lower rotor up, whose
  drag torque is +z FRD: nose right (positive r).
- Cyclic: servo_roll / servo_pitch pass through (fractions of the 15 deg swashplate tilt).

Rotor-lag matching: the two rotors follow their speed commands with different lags (upper 0.185 s,
lower 0.115 s), so every collective change would briefly unbalance the drag torques and yaw the
vehicle (from rest, by tens of degrees on a spin-up). The faster rotor's command therefore passes
through (tau_fast s + 1) / (tau_slow s + 1), which makes its speed follow with the slower lag:
the two speeds then move together and the torque balance holds through the transient. This filter
never overshoots its input, so it cannot push a command out of range.

Saturation priority: collective first (clamped to what both rotors can give with y = 0), then
yaw is limited to what the rotors have left; servos are clipped on their own. The returned flags
tell the controllers which way each demand was clipped, for their anti-windup.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from autopilot.hal.frames import ActuatorFrame
from autopilot.params import ParamGroup, ParamSpec

MIXER_PARAMS = ParamGroup(
    ParamSpec("MOT_HOVER_U", 0.7086, 0.05, 0.98, "norm", "Upper motor command at hover trim"),
    ParamSpec("MOT_HOVER_L", 0.7470, 0.05, 0.98, "norm", "Lower motor command at hover trim"),
    ParamSpec("MOT_UP_SHARE", 0.3923, 0.05, 0.95, "1", "Upper rotor share of hover thrust"),
    ParamSpec("MOT_MIN", 0.15, 0.0, 0.9, "norm", "Lowest motor command while flying"),
    ParamSpec("MOT_TAU_U", 0.185, 0.0, 2.0, "s", "Upper rotor speed time constant"),
    ParamSpec("MOT_TAU_L", 0.115, 0.0, 2.0, "s", "Lower rotor speed time constant"),
)


@dataclass(frozen=True, slots=True)
class MixerDemand:
    """collective: thrust over hover thrust (1 = hover); yaw: differential (-1..1, > 0 nose
    right); servo_roll / servo_pitch: cyclic as fractions of full tilt (-1..1)."""

    collective: float
    yaw: float
    servo_roll: float
    servo_pitch: float


@dataclass(frozen=True, slots=True)
class MixerResult:
    """The clipped actuator frame and, per demand, how it was clipped (+1 high, -1 low, 0 not),
    with the collective and yaw actually applied."""

    frame: ActuatorFrame
    collective: float
    yaw: float
    collective_sat: int
    yaw_sat: int
    roll_sat: int
    pitch_sat: int


def _clip(value: float, lo: float, hi: float) -> tuple[float, int]:
    if value > hi:
        return hi, 1
    if value < lo:
        return lo, -1
    return value, 0


class CoaxMixer:
    """params: a Mapping holding MIXER_PARAMS' names (values re-read on every call: cheap)."""

    def __init__(self, params: Mapping[str, float]) -> None:
        missing = [s.name for s in MIXER_PARAMS if s.name not in params]
        if missing:
            raise ValueError(f"CoaxMixer: parameters missing: {', '.join(missing)}")
        self._params = params
        self.reset()

    def reset(self, rotors_stopped: bool = False) -> None:
        """Forget the lag-matching filter. rotors_stopped: the rotors are known to stand still
        (the filter then starts from 0); otherwise it starts from the next command, as if the
        rotors had settled on it."""
        self._lag_state: float | None = 0.0 if rotors_stopped else None

    def _match_lags(self, motor_u: float, motor_l: float, dt_s: float) -> tuple[float, float]:
        tau_u, tau_l = float(self._params["MOT_TAU_U"]), float(self._params["MOT_TAU_L"])
        if dt_s <= 0.0 or tau_u == tau_l:
            return motor_u, motor_l
        fast_is_lower = tau_l < tau_u
        tau_fast, tau_slow = (tau_l, tau_u) if fast_is_lower else (tau_u, tau_l)
        x = motor_l if fast_is_lower else motor_u
        # (tau_f s + 1)/(tau_s s + 1) = tau_f/tau_s + (1 - tau_f/tau_s) * 1/(tau_s s + 1); the
        # low-pass is discretised exactly for a command held over dt_s.
        if self._lag_state is None:
            self._lag_state = x
        else:
            self._lag_state += (x - self._lag_state) * (1.0 - math.exp(-dt_s / tau_slow))
        ratio = tau_fast / tau_slow
        y = ratio * x + (1.0 - ratio) * self._lag_state
        return (motor_u, y) if fast_is_lower else (y, motor_l)

    def mix(self, t_us: int, demand: MixerDemand, dt_s: float = 0.0) -> MixerResult:
        """Actuator commands for the demand at t_us (armed=True); dt_s since the previous call
        drives the rotor-lag matching (0: no filtering, e.g. for a single evaluation)."""
        values = (demand.collective, demand.yaw, demand.servo_roll, demand.servo_pitch, dt_s)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"mixer demand and dt_s must be finite, got {demand}, {dt_s}")
        p = self._params
        hu, hl = float(p["MOT_HOVER_U"]), float(p["MOT_HOVER_L"])
        share_u = float(p["MOT_UP_SHARE"])
        rho = share_u / (1.0 - share_u)
        m_min = float(p["MOT_MIN"])

        # Squared-speed ratios relative to hover each rotor can reach: [lo_x, hi_x].
        lo_u, hi_u = (m_min / hu) ** 2, 1.0 / hu**2
        lo_l, hi_l = (m_min / hl) ** 2, 1.0 / hl**2
        t, t_sat = _clip(demand.collective, max(lo_u, lo_l), min(hi_u, hi_l))
        # What is left for yaw: lo_u <= t(1-y) <= hi_u and lo_l <= t(1+rho*y) <= hi_l.
        y_hi = min(1.0 - lo_u / t, (hi_l / t - 1.0) / rho)
        y_lo = max(1.0 - hi_u / t, (lo_l / t - 1.0) / rho)
        y, y_sat = _clip(demand.yaw, y_lo, y_hi)
        motor_u = hu * math.sqrt(max(t * (1.0 - y), 0.0))
        motor_l = hl * math.sqrt(max(t * (1.0 + rho * y), 0.0))
        motor_u, motor_l = self._match_lags(motor_u, motor_l, dt_s)
        roll, roll_sat = _clip(demand.servo_roll, -1.0, 1.0)
        pitch, pitch_sat = _clip(demand.servo_pitch, -1.0, 1.0)
        frame = ActuatorFrame(
            t_us=int(t_us),
            motor_upper=min(max(motor_u, 0.0), 1.0),
            motor_lower=min(max(motor_l, 0.0), 1.0),
            servo_roll=roll,
            servo_pitch=pitch,
            armed=True,
        )
        return MixerResult(frame, t, y, t_sat, y_sat, roll_sat, pitch_sat)

    def stopped(self, t_us: int) -> ActuatorFrame:
        """Motors stopped and servos centred (idle on the ground); the lag matching restarts
        from standing rotors."""
        self.reset(rotors_stopped=True)
        return ActuatorFrame(t_us=int(t_us), armed=True)
