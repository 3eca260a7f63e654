"""The baseline controller: a cascaded PID, position -> velocity -> attitude -> rate -> mixer.

Loops (NED / FRD, SI units):
- position (P, 1/s) gives a velocity setpoint, limited to the horizontal and climb/descent speeds;
- velocity (PID) gives an acceleration setpoint, plus the setpoint's feed-forward acceleration;
- the acceleration sets the thrust direction (tilt, limited to MPC_TILTMAX) and the collective
  (thrust over hover thrust, projected on the current thrust axis);
- attitude (P, 1/s, tilt before yaw) gives body-rate setpoints;
- rate (PID) gives the swashplate servos (roll, pitch) and the rotor differential (yaw);
- the coaxial mixer (autopilot.control.mixer) turns them into rotor-speed commands.

Which loops run follows autopilot.setpoint: per axis, a finite position closes position and
velocity (velocity is then feed-forward); a finite velocity alone closes velocity; otherwise the
horizontal axes take roll_rad / pitch_rad and the vertical axis thrust_frac (manual and
stabilised flight). NaN components mean "not set" (the commander's altitude-only setpoints).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from autopilot.control.attitude import attitude_rate_setpoint, tilt_from_accel
from autopilot.control.mixer import MIXER_PARAMS, CoaxMixer, MixerDemand
from autopilot.control.pid import PidAxis, PidGains
from autopilot.hal.frames import ActuatorFrame
from autopilot.nav_state import NavState
from autopilot.params import ParamGroup, ParamSpec
from autopilot.setpoint import Setpoint
from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import quat_to_rotmat

POSITION_PARAMS = ParamGroup(
    ParamSpec("MPC_XY_P", 0.95, 0.0, 10.0, "1/s", "Horizontal position gain"),
    ParamSpec("MPC_Z_P", 1.5, 0.0, 10.0, "1/s", "Vertical position gain"),
    ParamSpec("MPC_XY_VEL_P", 4.0, 0.0, 20.0, "1/s", "Horizontal velocity P gain"),
    ParamSpec("MPC_XY_VEL_I", 0.2, 0.0, 20.0, "1/s2", "Horizontal velocity I gain"),
    ParamSpec("MPC_XY_VEL_D", 0.0, 0.0, 5.0, "1", "Horizontal velocity D gain"),
    ParamSpec("MPC_Z_VEL_P", 4.0, 0.0, 30.0, "1/s", "Vertical velocity P gain"),
    ParamSpec("MPC_Z_VEL_I", 2.0, 0.0, 30.0, "1/s2", "Vertical velocity I gain"),
    ParamSpec("MPC_XY_VEL_MAX", 0.7, 0.05, 5.0, "m/s", "Largest horizontal speed"),
    ParamSpec("MPC_Z_VEL_MAX_UP", 1.0, 0.05, 5.0, "m/s", "Largest climb speed"),
    ParamSpec("MPC_Z_VEL_MAX_DN", 0.7, 0.05, 5.0, "m/s", "Largest descent speed"),
    ParamSpec("MPC_ACC_HOR_MAX", 3.0, 0.1, 10.0, "m/s2", "Largest horizontal accel setpoint"),
    ParamSpec("MPC_TILTMAX", 25.0, 3.0, 68.0, "deg", "Largest tilt"),
    ParamSpec("MPC_THR_MIN", 0.4, 0.0, 1.0, "1", "Least collective (thrust/hover)"),
    ParamSpec("MPC_THR_MAX", 1.6, 1.0, 3.0, "1", "Most collective (thrust/hover)"),
    ParamSpec("MPC_I_XY_MAX", 1.5, 0.0, 5.0, "m/s2", "Horizontal velocity integrator bound"),
    ParamSpec("MPC_I_Z_MAX", 3.0, 0.0, 9.0, "m/s2", "Vertical velocity integrator bound"),
)

# Default gains, tuned on the JSBSim CoaX model (sitl/aircraft/coax) and checked by
# tests/sitl/test_closed_loop_truth.py. Roll/pitch: the stabiliser bar and the body form a
# barely damped ~10 rad/s mode (bar stiffness 0.19 N m/rad on 1.84e-3 kg m^2); the rate loop's
# D term is what damps it. With the 0.08 s disc lag and ~15 ms loop delay the linearised roll
# axis has closed-loop damping >= 0.57 for these values, and turns unstable without D.
# Yaw: the rotors give ~0.084 N m per unit differential against 8.8e-4 N m s of yaw damping;
# the rate P puts the crossover near 10 rad/s with ~40 deg phase margin behind the 0.185 s
# (matched) rotor lag. Horizontal velocity: P only in effect (I small), as the rate
# integrators already hold the cyclic trim; I > 0 keeps a steady wind from leaving an offset.
ATTITUDE_PARAMS = ParamGroup(
    ParamSpec("MC_ROLL_P", 6.0, 0.0, 30.0, "1/s", "Roll angle gain"),
    ParamSpec("MC_PITCH_P", 6.0, 0.0, 30.0, "1/s", "Pitch angle gain"),
    ParamSpec("MC_YAW_P", 2.5, 0.0, 20.0, "1/s", "Yaw angle gain"),
    ParamSpec("MC_ROLLRATE_P", 1.0, 0.0, 5.0, "s/rad", "Roll rate P (servo per rad/s)"),
    ParamSpec("MC_ROLLRATE_I", 3.0, 0.0, 20.0, "1/rad", "Roll rate I"),
    ParamSpec("MC_ROLLRATE_D", 0.07, 0.0, 1.0, "s2/rad", "Roll rate D"),
    ParamSpec("MC_PITCHRATE_P", 1.0, 0.0, 5.0, "s/rad", "Pitch rate P (servo per rad/s)"),
    ParamSpec("MC_PITCHRATE_I", 3.0, 0.0, 20.0, "1/rad", "Pitch rate I"),
    ParamSpec("MC_PITCHRATE_D", 0.07, 0.0, 1.0, "s2/rad", "Pitch rate D"),
    ParamSpec("MC_YAWRATE_P", 0.07, 0.0, 1.0, "s/rad", "Yaw rate P (differential per rad/s)"),
    ParamSpec("MC_YAWRATE_I", 0.15, 0.0, 5.0, "1/rad", "Yaw rate I"),
    # 3 and 2 rad/s, the values the gains were tuned with (exact through degrees and back).
    ParamSpec(
        "MC_RP_RATE_MAX", math.degrees(3.0), 5.0, 1000.0, "deg/s", "Largest roll/pitch rate sp"
    ),
    ParamSpec("MC_YAWRATE_MAX", math.degrees(2.0), 5.0, 1000.0, "deg/s", "Largest yaw rate sp"),
    ParamSpec("MC_RATE_I_MAX", 0.5, 0.0, 1.0, "norm", "Roll/pitch rate integrator bound (servo)"),
    ParamSpec("MC_YR_I_MAX", 0.3, 0.0, 1.0, "norm", "Yaw rate integrator bound (differential)"),
    ParamSpec("MC_DTERM_CUT", 20.0, 0.0, 50.0, "Hz", "Rate D-term low-pass corner (0: off)"),
)

CONTROL_PARAMS = (POSITION_PARAMS, ATTITUDE_PARAMS, MIXER_PARAMS)


def _component(vec: np.ndarray | None, i: int) -> float:
    """Component i of an optional setpoint vector, NaN when unset."""
    if vec is None:
        return math.nan
    return float(vec[i])


def _check_inputs(setpoint: Setpoint, nav: NavState, dt_s: float) -> None:
    """Raise ValueError (before any state changes) on inputs the loops cannot use."""
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be a positive finite number, got {dt_s!r}")
    for name in ("pos_ned_m", "vel_ned_mps", "accel_ned_mps2"):
        vec = getattr(setpoint, name)
        if vec is not None and np.shape(vec) != (3,):
            raise ValueError(f"setpoint.{name} must have shape (3,), got {np.shape(vec)}")
    if setpoint.idle:
        return
    for name in ("pos_ned_m", "vel_ned_mps", "omega_frd_radps"):
        vec = np.asarray(getattr(nav, name), dtype=float)
        if vec.shape != (3,) or not np.all(np.isfinite(vec)):
            raise ValueError(f"nav.{name} must be finite with shape (3,), got {vec!r}")
    q = np.asarray(nav.q_ned_frd, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(float(q @ q) - 1.0) > 1e-3:
        raise ValueError(f"nav.q_ned_frd must be a unit quaternion, got {q!r}")


def _finite_or_none(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


class CascadedPid:
    """The baseline Controller (autopilot.control.controller.Controller).

    params: a Mapping with every name of CONTROL_PARAMS (a ParamRegistry works); gains are rebuilt
    when its `revision` changes (every call, if it has none).
    """

    def __init__(self, params: Mapping[str, float]) -> None:
        names = [spec.name for group in CONTROL_PARAMS for spec in group]
        missing = [n for n in names if n not in params]
        if missing:
            raise ValueError(f"CascadedPid: parameters missing: {', '.join(missing)}")
        self._params = params
        self._names = names
        self._degree_names = [
            spec.name for group in CONTROL_PARAMS for spec in group if spec.units.startswith("deg")
        ]
        self._revision: object = object()
        self._p: dict[str, float] = {}
        self._mixer = CoaxMixer(params)
        self._vel_xy = [PidAxis(PidGains(0.0)) for _ in range(2)]
        self._vel_z = PidAxis(PidGains(0.0))
        self._rate = [PidAxis(PidGains(0.0)) for _ in range(3)]
        self._yaw_hold: float | None = None
        self._refresh_params()

    def _refresh_params(self) -> None:
        revision = getattr(self._params, "revision", None)
        if revision is not None and revision == self._revision:
            return
        p = {n: float(self._params[n]) for n in self._names}
        for name in self._degree_names:  # declared in degrees for people; the loops use radians
            p[name] = math.radians(p[name])
        self._p = p
        self._revision = revision if revision is not None else object()
        for axis in self._vel_xy:
            axis.gains = PidGains(
                p["MPC_XY_VEL_P"], p["MPC_XY_VEL_I"], p["MPC_XY_VEL_D"], p["MPC_I_XY_MAX"]
            )
        self._vel_z.gains = PidGains(p["MPC_Z_VEL_P"], p["MPC_Z_VEL_I"], 0.0, p["MPC_I_Z_MAX"])
        cut = p["MC_DTERM_CUT"]
        self._rate[0].gains = PidGains(
            p["MC_ROLLRATE_P"], p["MC_ROLLRATE_I"], p["MC_ROLLRATE_D"], p["MC_RATE_I_MAX"], cut
        )
        self._rate[1].gains = PidGains(
            p["MC_PITCHRATE_P"], p["MC_PITCHRATE_I"], p["MC_PITCHRATE_D"], p["MC_RATE_I_MAX"], cut
        )
        self._rate[2].gains = PidGains(p["MC_YAWRATE_P"], p["MC_YAWRATE_I"], 0.0, p["MC_YR_I_MAX"])

    def reset(self) -> None:
        """Forget integrators, filters and the held heading. The rotors are taken to stand
        still (the runtime resets on arming), so the mixer's rotor-lag matching starts from
        zero; a freshly constructed controller instead assumes the rotors settled on its first
        command (e.g. a test that starts in hover)."""
        for axis in (*self._vel_xy, self._vel_z, *self._rate):
            axis.reset()
        self._mixer.reset(rotors_stopped=True)
        self._yaw_hold = None

    # -- the loops ------------------------------------------------------------------------------

    def _velocity_setpoint(self, sp: Setpoint, nav: NavState) -> np.ndarray:
        """Velocity setpoint (NED, m/s; NaN where the axis is not velocity-controlled)."""
        p = self._p
        vel = np.full(3, math.nan)
        for i in range(3):
            pos_i = _component(sp.pos_ned_m, i)
            ff_i = _component(sp.vel_ned_mps, i)
            if math.isfinite(pos_i):
                gain = p["MPC_XY_P"] if i < 2 else p["MPC_Z_P"]
                vel[i] = gain * (pos_i - float(nav.pos_ned_m[i])) + (
                    ff_i if math.isfinite(ff_i) else 0.0
                )
            elif math.isfinite(ff_i):
                vel[i] = ff_i
        if np.all(np.isfinite(vel[:2])):
            vel[:2] = _clip_norm(vel[:2], p["MPC_XY_VEL_MAX"])
        if math.isfinite(vel[2]):
            vel[2] = min(max(vel[2], -p["MPC_Z_VEL_MAX_UP"]), p["MPC_Z_VEL_MAX_DN"])
        return vel

    def update(self, setpoint: Setpoint, nav: NavState, dt_s: float) -> ActuatorFrame:
        """One control step of dt_s seconds: the actuator frame for nav.t_us."""
        _check_inputs(setpoint, nav, dt_s)
        if setpoint.idle:
            self.reset()
            return self._mixer.stopped(nav.t_us)
        self._refresh_params()
        p = self._p
        r_ned_frd = quat_to_rotmat(nav.q_ned_frd)
        yaw_now = nav.yaw_rad

        vel_sp = self._velocity_setpoint(setpoint, nav)
        accel_ff = np.array([_component(setpoint.accel_ned_mps2, i) for i in range(3)])
        accel_ff = np.where(np.isfinite(accel_ff), accel_ff, 0.0)
        horizontal_vel = bool(np.all(np.isfinite(vel_sp[:2])))
        roll_in, pitch_in = _finite_or_none(setpoint.roll_rad), _finite_or_none(setpoint.pitch_rad)
        if not horizontal_vel and (roll_in is None or pitch_in is None):
            vel_sp[:2] = 0.0  # nothing asked of the horizontal axes: brake to a stop
            horizontal_vel = True

        # Yaw setpoint: an angle (with its rate as feed-forward), a rate alone (the heading is
        # then wherever the rate leaves it), or neither: hold the heading it had then.
        yaw_rate_in = _finite_or_none(setpoint.yaw_rate_radps)
        yaw_in = _finite_or_none(setpoint.yaw_rad)
        yaw_rate_ff = 0.0 if yaw_rate_in is None else yaw_rate_in
        if yaw_in is not None:
            yaw_sp = yaw_in
            self._yaw_hold = None
        elif yaw_rate_in is not None:
            yaw_sp = yaw_now
            self._yaw_hold = None
        else:
            if self._yaw_hold is None:
                self._yaw_hold = yaw_now
            yaw_sp = self._yaw_hold

        accel_sp = accel_ff.copy()
        if horizontal_vel:
            err = vel_sp[:2] - nav.vel_ned_mps[:2]
            for i in range(2):
                accel_sp[i] += self._vel_xy[i].update(
                    float(err[i]), dt_s, float(nav.vel_ned_mps[i])
                )
            accel_sp[:2] = _clip_norm(accel_sp[:2], p["MPC_ACC_HOR_MAX"])
        else:
            for axis in self._vel_xy:
                axis.reset()

        vertical_vel = math.isfinite(vel_sp[2])
        if vertical_vel:
            accel_sp[2] += self._vel_z.update(float(vel_sp[2] - nav.vel_ned_mps[2]), dt_s)
        else:
            self._vel_z.reset()

        if horizontal_vel:
            roll_sp, pitch_sp, force, limited = tilt_from_accel(
                accel_sp, yaw_sp, p["MPC_TILTMAX"], STANDARD_GRAVITY_MPS2
            )
            for i, axis in enumerate(self._vel_xy):
                axis.report_saturation(int(np.sign(accel_sp[i])) if limited else 0)
        else:
            assert roll_in is not None and pitch_in is not None  # else horizontal_vel is set
            tilt_max = p["MPC_TILTMAX"]
            roll_sp = min(max(roll_in, -tilt_max), tilt_max)
            pitch_sp = min(max(pitch_in, -tilt_max), tilt_max)
            force = np.array([0.0, 0.0, accel_sp[2] - STANDARD_GRAVITY_MPS2])

        # Collective: the thrust along the current thrust axis that gives the vertical demand.
        cos_tilt = max(float(r_ned_frd[2, 2]), 0.5)
        if vertical_vel:
            collective = -min(force[2], 0.0) / (STANDARD_GRAVITY_MPS2 * cos_tilt)
        elif setpoint.thrust_frac is not None and math.isfinite(setpoint.thrust_frac):
            frac = min(max(setpoint.thrust_frac, 0.0), 1.0)
            collective = p["MPC_THR_MIN"] + frac * (p["MPC_THR_MAX"] - p["MPC_THR_MIN"])
        else:
            collective = 1.0 / cos_tilt
        collective_limited = min(max(collective, p["MPC_THR_MIN"]), p["MPC_THR_MAX"])

        # Attitude -> body-rate setpoint, plus the yaw-rate feed-forward seen in body axes.
        gains = np.array([p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"]])
        rate_sp = attitude_rate_setpoint(nav.q_ned_frd, roll_sp, pitch_sp, yaw_sp, gains)
        rate_sp = rate_sp + r_ned_frd.T @ np.array([0.0, 0.0, yaw_rate_ff])
        rp_max = p["MC_RP_RATE_MAX"]
        rate_sp[:2] = np.clip(rate_sp[:2], -rp_max, rp_max)
        rate_sp[2] = min(max(rate_sp[2], -p["MC_YAWRATE_MAX"]), p["MC_YAWRATE_MAX"])

        rate_err = rate_sp - nav.omega_frd_radps
        omega = nav.omega_frd_radps
        out = [self._rate[i].update(float(rate_err[i]), dt_s, float(omega[i])) for i in range(3)]
        demand = MixerDemand(collective_limited, out[2], out[0], out[1])
        result = self._mixer.mix(nav.t_us, demand, dt_s)
        self._rate[0].report_saturation(result.roll_sat)
        self._rate[1].report_saturation(result.pitch_sat)
        self._rate[2].report_saturation(result.yaw_sat)
        # More collective means accelerating up (negative NED z): the signs flip.
        sat = result.collective_sat or (
            1 if collective > p["MPC_THR_MAX"] else (-1 if collective < p["MPC_THR_MIN"] else 0)
        )
        self._vel_z.report_saturation(-sat)
        return result.frame
