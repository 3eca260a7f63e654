"""The baseline controller: a cascaded PID, position -> velocity -> attitude -> rate,
N rows at once.

Loops (NED / FRD, SI units):
- position (P, 1/s) gives a velocity setpoint, limited to the horizontal and climb/descent speeds;
- velocity (PID) gives an acceleration setpoint, plus the setpoint's feed-forward acceleration;
- the acceleration sets the thrust direction (tilt, limited to MPC_TILTMAX) and the collective
  (thrust over hover thrust, projected on the current thrust axis);
- attitude (P, 1/s, tilt before yaw) gives body-rate setpoints;
- rate (PID) gives the cyclic (roll, pitch) and yaw demands (autopilot.control.demand); the
  airframe's mixer (autopilot.control.mixers) runs after it and reports its clipping back.

Which loops run follows autopilot.setpoint: per axis, a finite position closes position and
velocity (velocity is then feed-forward); a finite velocity alone closes velocity; otherwise the
horizontal axes take roll_rad / pitch_rad and the vertical axis thrust_frac (manual and
stabilised flight). NaN components mean "not set" (the commander's altitude-only setpoints).

State per row (integrators, filters, the held heading) lives in arrays of shape (N, ...). The
loops are written once, component by component, in the arithmetic of
autopilot.control.elementwise: one vehicle runs them on Python floats, a batch on (N,) numpy
columns (no Python loop over rows).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from autopilot.control.attitude import attitude_rate_setpoint, tilt_from_accel, yaw_share
from autopilot.control.batch import NavBatch, SetpointBatch
from autopilot.control.controller import ControllerBase
from autopilot.control.demand import DemandBatch, Saturation
from autopilot.control.elementwise import Ops, Value, as_column, column, columns, ops_for, store
from autopilot.control.mixers import MIXER_PARAMS
from autopilot.control.param_rows import ParamRows, Params
from autopilot.control.pid import PidBank, PidGains
from autopilot.params import ParamGroup, ParamSpec
from flightcore.constants import STANDARD_GRAVITY_MPS2

NAN = math.nan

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

CASCADED_PID_PARAMS = (POSITION_PARAMS, ATTITUDE_PARAMS)
# The baseline flight control: the controller and every airframe's mixer (autopilot.control.chain).
CONTROL_PARAMS = (*CASCADED_PID_PARAMS, *MIXER_PARAMS)
_DEGREE_NAMES = [
    spec.name for group in CASCADED_PID_PARAMS for spec in group if spec.units.startswith("deg")
]


def check_inputs(setpoints: SetpointBatch, nav: NavBatch, dt_s: np.ndarray, n: int) -> None:
    """Raise ValueError (before any state changes) on inputs a controller of n rows cannot use:
    dt_s not positive and finite, shapes that do not fit, a non-finite or non-unit estimate in a
    row that is not idle (an idle row's estimate may be anything)."""
    if dt_s.ndim == 0:
        dt_ok = bool(math.isfinite(dt_s) and dt_s > 0.0)
    else:
        dt_ok = dt_s.shape == (n,) and bool(np.isfinite(dt_s).all() and (dt_s > 0.0).all())
    if not dt_ok:
        raise ValueError(f"dt_s must be a positive finite number (per row), got {dt_s!r}")
    if setpoints.n != n or nav.n != n:
        raise ValueError(f"{setpoints.n} setpoints and {nav.n} estimates for {n} rows")
    for name in ("pos_ned_m", "vel_ned_mps", "accel_ned_mps2"):
        if getattr(setpoints, name).shape != (n, 3):
            raise ValueError(f"setpoint.{name} must have shape ({n}, 3)")
    names = ("pos_ned_m", "vel_ned_mps", "omega_frd_radps", "q_ned_frd")
    vectors = [getattr(nav, name) for name in names]
    if [v.shape for v in vectors] != [(n, 3), (n, 3), (n, 3), (n, 4)]:
        raise ValueError(f"nav vectors must have shapes (N, 3) and (N, 4) for N = {n}")


def _nav_fault(setpoints: SetpointBatch, nav: NavBatch) -> str:
    """What is wrong with the estimate of a row that is not idle (the slow path of a refusal)."""
    flying = ~setpoints.idle
    for name in ("pos_ned_m", "vel_ned_mps", "omega_frd_radps"):
        vec = getattr(nav, name)
        if not np.isfinite(vec[flying]).all():
            return f"nav.{name} must be finite with shape (3,), got {vec!r}"
    return f"nav.q_ned_frd must be a unit quaternion, got {nav.q_ned_frd!r}"


def _clip_norm_xy(ops: Ops, x: Value, y: Value, limit: Value) -> tuple[Value, Value]:
    """(x, y) scaled down to a norm of at most limit (> 0): limit / max(norm, limit) is exactly
    1 within it, and NaN stays NaN."""
    scale = limit / ops.maximum(ops.sqrt(x * x + y * y), limit)
    return x * scale, y * scale


def _limit(ops: Ops, x: Value, lo: Value, hi: Value) -> Value:
    return ops.minimum(ops.maximum(x, lo), hi)


class CascadedPid(ControllerBase):
    """The baseline Controller (autopilot.control.controller.Controller) for n rows.

    params: a Mapping with every name of CASCADED_PID_PARAMS (a ParamRegistry works), shared by
    all rows, or a sequence of n of them (n candidate tunings); gains are rebuilt when a
    mapping's `revision` changes (every call, if it has none).
    """

    def __init__(self, params: Params, n: int | None = None) -> None:
        if n is None:
            n = 1 if isinstance(params, Mapping) else len(params)
        names = [spec.name for group in CASCADED_PID_PARAMS for spec in group]
        self.n = n
        self._ops = ops_for(n)
        self._params = ParamRows(params, names, n, "CascadedPid")
        self._vel = PidBank(n, 3)  # north, east, down
        self._rate = PidBank(n, 3)  # roll, pitch, yaw
        self._yaw_hold = np.full(n, NAN)  # NaN: no heading held
        self._collective = np.ones(n)  # this step's collective before its limits
        self._idle = np.zeros(n, dtype=bool)
        self._refresh_params()

    def _refresh_params(self) -> None:
        if not self._params.refresh():
            return
        p = dict(self._params.values())
        for name in _DEGREE_NAMES:  # declared in degrees for people; the loops use radians
            p[name] = np.radians(p[name])
        ops, n = self._ops, self.n

        def axes(*cols: np.ndarray | float) -> np.ndarray:
            out = np.empty((n, len(cols)))
            for j, c in enumerate(cols):
                out[:, j] = c
            return out

        self._vel_gains = PidGains(
            ops,
            kp=axes(p["MPC_XY_VEL_P"], p["MPC_XY_VEL_P"], p["MPC_Z_VEL_P"]),
            ki=axes(p["MPC_XY_VEL_I"], p["MPC_XY_VEL_I"], p["MPC_Z_VEL_I"]),
            kd=axes(p["MPC_XY_VEL_D"], p["MPC_XY_VEL_D"], 0.0),
            i_limit=axes(p["MPC_I_XY_MAX"], p["MPC_I_XY_MAX"], p["MPC_I_Z_MAX"]),
            d_cutoff_hz=np.zeros((n, 3)),
        )
        cut = p["MC_DTERM_CUT"]
        self._rate_gains = PidGains(
            ops,
            kp=axes(p["MC_ROLLRATE_P"], p["MC_PITCHRATE_P"], p["MC_YAWRATE_P"]),
            ki=axes(p["MC_ROLLRATE_I"], p["MC_PITCHRATE_I"], p["MC_YAWRATE_I"]),
            kd=axes(p["MC_ROLLRATE_D"], p["MC_PITCHRATE_D"], 0.0),
            i_limit=axes(p["MC_RATE_I_MAX"], p["MC_RATE_I_MAX"], p["MC_YR_I_MAX"]),
            d_cutoff_hz=axes(cut, cut, 0.0),
        )
        shares = [
            yaw_share((r, pt, y))
            for r, pt, y in zip(p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"], strict=True)
        ]
        weight, yaw_gain = (np.array(v) for v in zip(*shares, strict=True))
        names = (
            "MPC_XY_P", "MPC_Z_P", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN",
            "MPC_ACC_HOR_MAX", "MPC_TILTMAX", "MPC_THR_MIN", "MPC_THR_MAX", "MC_ROLL_P",
            "MC_PITCH_P", "MC_RP_RATE_MAX", "MC_YAWRATE_MAX",
        )  # fmt: skip
        g = {name: column(p[name], ops) for name in names}
        g["tan_tilt_max"] = column(np.tan(p["MPC_TILTMAX"]), ops)
        g["thr_span"] = column(p["MPC_THR_MAX"] - p["MPC_THR_MIN"], ops)
        g["yaw_weight"] = column(weight, ops)
        g["yaw_gain"] = column(yaw_gain, ops)
        self._g = g

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget integrators, filters and the held heading (of the masked rows, or all)."""
        sel = slice(None) if rows is None else rows
        self._vel.reset(rows)
        self._rate.reset(rows)
        self._yaw_hold[sel] = NAN
        self._collective[sel] = 1.0

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> DemandBatch:
        """One control step of dt_s seconds for every row: the demands for nav.t_us."""
        dt = np.asarray(dt_s, dtype=float)
        check_inputs(setpoints, nav, dt, self.n)
        self._refresh_params()
        ops, g, sp = self._ops, self._g, setpoints
        dt_v = float(dt) if dt.ndim == 0 else column(dt, ops)
        pos, vel = columns(nav.pos_ned_m, ops), columns(nav.vel_ned_mps, ops)
        omega = columns(nav.omega_frd_radps, ops)
        w, x, y, z = columns(nav.q_ned_frd, ops)
        # One sum per row: non-finite when any component is; a non-finite q is not unit either.
        total = pos[0] + pos[1] + pos[2] + vel[0] + vel[1] + vel[2] + omega[0] + omega[1] + omega[2]
        sound = ops.isfinite(total) & (abs(w * w + x * x + y * y + z * z - 1.0) <= 1e-3)
        idle = column(sp.idle, ops)
        if not ops.all(sound | idle):
            raise ValueError(_nav_fault(sp, nav))
        yaw_now = column(nav.euler_rad[:, 2], ops)
        roll_in, pitch_in = column(sp.roll_rad, ops), column(sp.pitch_rad, ops)
        yaw_in, yaw_rate_in = column(sp.yaw_rad, ops), column(sp.yaw_rate_radps, ops)
        thrust_in = column(sp.thrust_frac, ops)

        # Position (P) -> velocity setpoint, the setpoint's velocity as feed-forward; NaN where an
        # axis is not velocity-controlled.
        vel_sp = []
        for i, (p_sp, v_sp, p_now) in enumerate(
            zip(columns(sp.pos_ned_m, ops), columns(sp.vel_ned_mps, ops), pos, strict=True)
        ):
            ff_given = ops.isfinite(v_sp)
            gain = g["MPC_XY_P"] if i < 2 else g["MPC_Z_P"]
            vel_sp.append(
                ops.where(
                    ops.isfinite(p_sp),
                    gain * (p_sp - p_now) + ops.where(ff_given, v_sp, 0.0),
                    ops.where(ff_given, v_sp, NAN),
                )
            )
        vx, vy = _clip_norm_xy(ops, vel_sp[0], vel_sp[1], g["MPC_XY_VEL_MAX"])
        vz = _limit(ops, vel_sp[2], -g["MPC_Z_VEL_MAX_UP"], g["MPC_Z_VEL_MAX_DN"])
        horizontal = ops.isfinite(vx) & ops.isfinite(vy)
        # Nothing asked of the horizontal axes: brake to a stop.
        brake = ops.logical_not(horizontal | (ops.isfinite(roll_in) & ops.isfinite(pitch_in)))
        if ops.any(brake):
            vx, vy, horizontal = (
                ops.where(brake, 0.0, vx),
                ops.where(brake, 0.0, vy),
                horizontal | brake,
            )
        vertical = ops.isfinite(vz)

        # Yaw setpoint: an angle (with its rate as feed-forward), a rate alone (the heading is
        # then wherever the rate leaves it), or neither: hold the heading it had then.
        yaw_given, rate_given = ops.isfinite(yaw_in), ops.isfinite(yaw_rate_in)
        hold = column(self._yaw_hold, ops)
        held = ops.where(ops.isnan(hold), yaw_now, hold)
        yaw_sp = ops.where(yaw_given, yaw_in, ops.where(rate_given, yaw_now, held))
        hold = ops.where(yaw_given | rate_given, NAN, held)

        # Velocity (PID) -> acceleration setpoint, plus the feed-forward.
        accel = self._vel.update(
            ops,
            self._vel_gains,
            [vx - vel[0], vy - vel[1], vz - vel[2]],
            dt_v,
            vel,
            [horizontal, horizontal, vertical],
        )
        ax, ay, az = (
            ops.where(ops.isfinite(ff), ff, 0.0) + a
            for ff, a in zip(columns(sp.accel_ned_mps2, ops), accel, strict=True)
        )
        # (Where the horizontal axes are open their acceleration is not used.)
        ax, ay = _clip_norm_xy(ops, ax, ay, g["MPC_ACC_HOR_MAX"])

        # The acceleration's direction -> tilt (the tilt limit's cut stops the horizontal
        # integrators in the direction it cut), or the sticks' attitude.
        roll_sp, pitch_sp, fz, limited = tilt_from_accel(
            ops, ax, ay, az, yaw_sp, g["tan_tilt_max"], STANDARD_GRAVITY_MPS2
        )
        cut = limited & horizontal
        self._vel.saturated[:, 0] = ops.sign(ax) * cut
        self._vel.saturated[:, 1] = ops.sign(ay) * cut
        sticks = ops.logical_not(horizontal)
        if ops.any(sticks):
            tilt_max = g["MPC_TILTMAX"]
            roll_sp = ops.where(sticks, _limit(ops, roll_in, -tilt_max, tilt_max), roll_sp)
            pitch_sp = ops.where(sticks, _limit(ops, pitch_in, -tilt_max, tilt_max), pitch_sp)
            fz = ops.where(sticks, az - STANDARD_GRAVITY_MPS2, fz)

        # Collective: the thrust along the current thrust axis that gives the vertical demand
        # (R_ned_frd[2, 2] is the thrust axis' cosine to the vertical).
        r22 = 1.0 - 2.0 * (x * x + y * y)
        cos_tilt = ops.maximum(r22, 0.5)
        thr_min, thr_max = g["MPC_THR_MIN"], g["MPC_THR_MAX"]
        collective = -ops.minimum(fz, 0.0) / (STANDARD_GRAVITY_MPS2 * cos_tilt)
        if ops.any(ops.logical_not(vertical)):
            frac = _limit(ops, thrust_in, 0.0, 1.0)
            open_loop = ops.where(
                ops.isfinite(thrust_in), thr_min + frac * g["thr_span"], 1.0 / cos_tilt
            )
            collective = ops.where(vertical, collective, open_loop)
        collective_limited = _limit(ops, collective, thr_min, thr_max)

        # Attitude (P, tilt before yaw) -> body-rate setpoint, plus the yaw-rate feed-forward
        # seen in body axes (R_ned_frd^T [0, 0, r] is r times the matrix's third row).
        p_sp, q_sp, r_sp = attitude_rate_setpoint(
            ops,
            (w, x, y, z),
            roll_sp,
            pitch_sp,
            yaw_sp,
            g["yaw_weight"],
            (g["MC_ROLL_P"], g["MC_PITCH_P"], g["yaw_gain"]),
        )
        if ops.any(rate_given):
            ff = ops.where(rate_given, yaw_rate_in, 0.0)
            p_sp = p_sp + 2.0 * (x * z - w * y) * ff
            q_sp = q_sp + 2.0 * (y * z + w * x) * ff
            r_sp = r_sp + r22 * ff
        rp_max, yaw_max = g["MC_RP_RATE_MAX"], g["MC_YAWRATE_MAX"]
        rates_sp = (
            _limit(ops, p_sp, -rp_max, rp_max),
            _limit(ops, q_sp, -rp_max, rp_max),
            _limit(ops, r_sp, -yaw_max, yaw_max),
        )

        # Rate (PID) -> cyclic and yaw demands.
        out = self._rate.update(
            ops,
            self._rate_gains,
            [s - o for s, o in zip(rates_sp, omega, strict=True)],
            dt_v,
            omega,
        )

        self._yaw_hold[:] = hold
        self._collective[:] = collective
        self._idle = sp.idle
        demands = [collective_limited, out[2], out[0], out[1]]
        if ops.any(idle):
            # Motors stopped: integrators, filters and the held heading start afresh.
            self.reset(sp.idle)
            demands = [ops.where(idle, 0.0, v) for v in demands]
        return DemandBatch(*(as_column(v, self.n) for v in demands))

    def report_saturation(self, saturation: Saturation) -> None:
        """The mixer's clipping of this step's demands, for the anti-windup of the rate loops and
        of the vertical velocity loop (with the collective's own limits)."""
        ops, g = self._ops, self._g
        flying = ops.logical_not(column(self._idle, ops))
        roll, pitch, yaw, lift = (
            column(f, ops)
            for f in (saturation.roll, saturation.pitch, saturation.yaw, saturation.collective)
        )
        store(self._rate.saturated, [roll * flying, pitch * flying, yaw * flying], ops)
        c = column(self._collective, ops)
        own = ops.where(c > g["MPC_THR_MAX"], 1, ops.where(c < g["MPC_THR_MIN"], -1, 0))
        # More collective means accelerating up (negative NED z): the signs flip.
        self._vel.saturated[:, 2] = -ops.where(lift != 0, lift, own) * flying
