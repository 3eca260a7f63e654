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
- Cyclic: roll_cyclic / pitch_cyclic pass through to servo_roll / servo_pitch (fractions of the
  15 deg swashplate tilt).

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

import numpy as np

from autopilot.control.demand import DemandBatch
from autopilot.control.elementwise import column, ops_for
from autopilot.control.mixers.base import MixBatch, MixerBase, clip_flagged, mix_result
from autopilot.control.param_rows import ParamRows, Params
from autopilot.params import ParamGroup, ParamSpec

COAX_MIXER_PARAMS = ParamGroup(
    ParamSpec("MOT_HOVER_U", 0.7086, 0.05, 0.98, "norm", "Upper motor command at hover trim"),
    ParamSpec("MOT_HOVER_L", 0.7470, 0.05, 0.98, "norm", "Lower motor command at hover trim"),
    ParamSpec("MOT_UP_SHARE", 0.3923, 0.05, 0.95, "1", "Upper rotor share of hover thrust"),
    ParamSpec("MOT_MIN", 0.15, 0.0, 0.9, "norm", "Lowest motor command while flying"),
    ParamSpec("MOT_TAU_U", 0.185, 0.0, 2.0, "s", "Upper rotor speed time constant"),
    ParamSpec("MOT_TAU_L", 0.115, 0.0, 2.0, "s", "Lower rotor speed time constant"),
)


class CoaxMixer(MixerBase):
    """params: a Mapping holding COAX_MIXER_PARAMS' names (one per row, or one for all n rows);
    values are re-read when its revision changes."""

    def __init__(self, params: Params, n: int = 1) -> None:
        self.n = n
        self._ops = ops_for(n)
        self._params = ParamRows(params, [s.name for s in COAX_MIXER_PARAMS], n, "CoaxMixer")
        # The lag-matching filter per row; NaN: start from the next command (rotors settled).
        self._lag_state = np.full(n, np.nan)
        self._armed = np.ones(n, dtype=bool)
        self._refresh()

    def _refresh(self) -> None:
        """Derived values of the parameters, when they changed."""
        if not self._params.refresh():
            return
        p = self._params.values()
        hu, hl = p["MOT_HOVER_U"], p["MOT_HOVER_L"]
        share_u = p["MOT_UP_SHARE"]
        m_min = p["MOT_MIN"]
        # Squared-speed ratios relative to hover each rotor can reach: [lo_x, hi_x].
        lo_u, hi_u = (m_min / hu) ** 2, 1.0 / hu**2
        lo_l, hi_l = (m_min / hl) ** 2, 1.0 / hl**2
        # Rotor-lag matching on the faster rotor's command: (tau_f s + 1)/(tau_s s + 1) =
        # tau_f/tau_s + (1 - tau_f/tau_s) * 1/(tau_s s + 1).
        tau_u, tau_l = p["MOT_TAU_U"], p["MOT_TAU_L"]
        lag_on = tau_u != tau_l
        fast_is_lower = tau_l < tau_u
        tau_fast = np.where(fast_is_lower, tau_l, tau_u)
        tau_slow = np.where(lag_on, np.where(fast_is_lower, tau_u, tau_l), 1.0)
        derived = {
            "hu": hu, "hl": hl, "rho": share_u / (1.0 - share_u), "lo_u": lo_u, "hi_u": hi_u,
            "lo_l": lo_l, "hi_l": hi_l, "t_lo": np.maximum(lo_u, lo_l),
            "t_hi": np.minimum(hi_u, hi_l), "lag_on": lag_on, "fast_is_lower": fast_is_lower,
            "neg_inv_tau_slow": -1.0 / tau_slow,
            "lag_ratio": np.where(lag_on, tau_fast / tau_slow, 1.0),
        }  # fmt: skip
        self._d = {k: column(v, self._ops) for k, v in derived.items()}

    def reset(self, rows: np.ndarray | None = None, rotors_stopped: bool = False) -> None:
        """Forget the lag-matching filter. rotors_stopped: the rotors are known to stand still
        (the filter then starts from 0); otherwise it starts from the next command, as if the
        rotors had settled on it."""
        start = 0.0 if rotors_stopped else np.nan
        if rows is None:
            self._lag_state[:] = start
        else:
            self._lag_state[rows] = start

    def mix_batch(
        self,
        t_us: np.ndarray,
        demand: DemandBatch,
        dt_s: float | np.ndarray = 0.0,
        idle: np.ndarray | None = None,
    ) -> MixBatch:
        """Actuator commands (armed) for the demands at t_us; dt_s since the previous call
        drives the rotor-lag matching (0: no filtering, e.g. for a single evaluation)."""
        ops, n = self._ops, self.n
        dt_a = np.asarray(dt_s, dtype=float)
        c, yaw, roll, pitch = (
            column(a, ops)
            for a in (demand.collective, demand.yaw, demand.roll_cyclic, demand.pitch_cyclic)
        )
        finite = (
            ops.isfinite(c + yaw + roll + pitch)
            if ops.scalar
            else np.isfinite(
                demand.collective + demand.yaw + demand.roll_cyclic + demand.pitch_cyclic
            ).all()
        )
        if not finite or not np.isfinite(dt_a).all():
            raise ValueError(f"mixer demand and dt_s must be finite, got {demand}, {dt_s}")
        if demand.n != n:
            raise ValueError(f"{demand.n} demands for a mixer of {n} rows")
        self._refresh()
        d = self._d
        dt = float(dt_a) if dt_a.ndim == 0 else column(dt_a, ops)
        stop = False if idle is None else column(idle, ops)
        if idle is not None:
            c = ops.where(stop, 1.0, c)  # any value in range: the row's outputs are replaced
        rho = d["rho"]
        t, t_sat = clip_flagged(ops, c, d["t_lo"], d["t_hi"])
        # What is left for yaw: lo_u <= t(1-y) <= hi_u and lo_l <= t(1+rho*y) <= hi_l.
        y_hi = ops.minimum(1.0 - d["lo_u"] / t, (d["hi_l"] / t - 1.0) / rho)
        y_lo = ops.maximum(1.0 - d["hi_u"] / t, (d["lo_l"] / t - 1.0) / rho)
        y, y_sat = clip_flagged(ops, yaw, y_lo, y_hi)
        motor_u = d["hu"] * ops.sqrt(ops.maximum(t * (1.0 - y), 0.0))
        motor_l = d["hl"] * ops.sqrt(ops.maximum(t * (1.0 + rho * y), 0.0))

        # Lag matching, the low-pass discretised exactly for a command held over dt_s.
        lower = d["fast_is_lower"]
        active = d["lag_on"] & (dt > 0.0)
        fast = ops.where(lower, motor_l, motor_u)
        old = column(self._lag_state, ops)
        stepped = old + (fast - old) * (1.0 - ops.exp(dt * d["neg_inv_tau_slow"]))
        state = ops.where(ops.isnan(old), fast, stepped)
        ratio = d["lag_ratio"]
        matched = ratio * fast + (1.0 - ratio) * state
        motor_u = ops.where(active & ops.logical_not(lower), matched, motor_u)
        motor_l = ops.where(active & lower, matched, motor_l)
        lag_state = ops.where(active, state, old)

        roll, roll_sat = clip_flagged(ops, roll, -1.0, 1.0)
        pitch, pitch_sat = clip_flagged(ops, pitch, -1.0, 1.0)
        motor_u = ops.minimum(ops.maximum(motor_u, 0.0), 1.0)
        motor_l = ops.minimum(ops.maximum(motor_l, 0.0), 1.0)
        flags = (t_sat, y_sat, roll_sat, pitch_sat)
        if idle is not None and ops.any(stop):
            # Motors stopped and servos centred (idle on the ground); the lag matching restarts
            # from standing rotors.
            motor_u, motor_l, roll, pitch, lag_state = (
                ops.where(stop, 0.0, v) for v in (motor_u, motor_l, roll, pitch, lag_state)
            )
            flags = tuple(ops.where(stop, 0, f) for f in flags)
        self._lag_state[:] = lag_state
        return mix_result(ops, n, t_us, (motor_u, motor_l, roll, pitch), self._armed, (t, y), flags)
