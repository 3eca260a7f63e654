"""The flying estimator: an unscented Kalman filter over position, velocity, attitude, IMU biases.

Attitude representation — USQUE-style multiplicative error. The filter state holds a three-element
rotation vector δθ of the attitude about a reference quaternion q_ref carried beside the filter
(q_ned_frd = q_ref ⊗ exp(δθ)); after every predict and every fused update the mean δθ is folded
into q_ref and zeroed. Chosen over Euler angles because it has no singularity at ±90° pitch, no
±180° yaw wrap inside the state (so filterpy's plain weighted mean and subtractive residual are
exact for the state), the error stays small where the unscented transform is accurate, and the
covariance keeps one meaning (body-axis attitude error) at every attitude. The covariance is kept
as it is through each reset: the reset's Jacobian differs from identity by half the folded angle,
which is a small fraction of a degree at 100 Hz.

Process model: the IMU is the control input (autopilot.estimation.process_model). Measurements,
each with its own function, noise, sigma gate and timestamp: mocap position + yaw (latency-
compensated), magnetometer (body field vs. a reference learned at alignment), sonar (tilt-corrected
range to the floor at z = 0).

Gates (PX4-style): per measurement axis the test ratio is y_i^2 / (gate^2 * S_ii); an update whose
largest ratio exceeds 1 is not fused and is counted as rejected.

Sigma points: Van der Merwe scaled with alpha = 1, beta = 2, kappa = 0. Every weight is then
non-negative, so the predicted covariance is a positive-weighted sum of outer products plus Q —
positive semi-definite by construction, which a 15-state filter with small alpha (large negative
centre weight) does not guarantee.

Cores (autopilot.estimation.cores): the unscented, square-root unscented or extended filter on
these models, chosen by EKF_FORM, each compiled (numba, autopilot.estimation.compiled) where the
compiler is available and numpy otherwise; which one runs is `implementation`, and the filter
says so in an event at its first sample and whenever it changes (take_events).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from autopilot.commander_api import Event, Severity
from autopilot.estimation.alignment import GroundAlignment
from autopilot.estimation.compiled import CompiledUnavailable, compiler_status
from autopilot.estimation.cores import (
    FILTER_FORMS,
    KIND_NAMES,
    MAG,
    MOCAP,
    SONAR,
    FilterCore,
    ProcessNoise,
)
from autopilot.estimation.process_model import (
    ACCEL_BIAS,
    ATT,
    GRAVITY_NED_MPS2,
    GYRO_BIAS,
    POS,
    STATE_DIM,
    VEL,
    process_noise,
)
from autopilot.estimation.sqrt_ukf import upper_sqrt
from autopilot.nav_state import EstimatorHealth, NavState
from autopilot.params import ParamGroup, ParamSpec
from flightcore.finite import all_finite
from flightcore.rotation import quat_normalize, quat_to_euler, quat_to_rotmat

# Default tuning: the MPU-6000 class IMU and Vicon class mocap of docs/reference.md, chosen by the
# NEES / NIS consistency of sitl/estimator_eval over seeded SITL flights (docs/estimation.md).
# Noise densities and bias walks are the datasheet figures (walks from the bias instability,
# K = B sqrt(3 / 100 s)), except the gyro's: 3.5e-4 rad/s/rtHz, not 8.7e-5, covers the error of
# integrating 100 Hz point samples of the airframe's rates (with the datasheet figure the
# attitude NEES is 8x its degrees of freedom). For the Memsense IMU set the EKF_GYR/ACC noises
# from its own datasheet (sitl.estimator_eval.tuning.tuning_for("memsense")). EKF_GB_ALIGN,
# the gyro-bias 1-sigma after a 1 s still alignment, is the gyro's density over sqrt(1 s) beside
# the Earth's rate and the 1.6e-4 rad/s by which the bias the filter tracks in flight differs from
# the sensor's (it also absorbs the systematic part of the integration error; measured).
ESTIMATION_PARAMS = (
    ParamGroup(
        ParamSpec(
            "EKF_FORM", 0.0, 0.0, 2.0, "enum", "Filter core: 0 UKF, 1 square-root UKF, 2 EKF"
        ),
        ParamSpec("EKF_GYR_NOISE", 3.5e-4, 1e-5, 1.0, "rad/s/rtHz", "Gyro noise density (process)"),
        ParamSpec("EKF_ACC_NOISE", 4e-3, 1e-4, 10.0, "m/s2/rtHz", "Accel noise density (process)"),
        ParamSpec("EKF_GYR_B_NOISE", 4e-6, 0.0, 1.0, "rad/s2/rtHz", "Gyro bias random walk"),
        ParamSpec("EKF_ACC_B_NOISE", 6e-5, 0.0, 1.0, "m/s3/rtHz", "Accel bias random walk"),
        ParamSpec("EKF_GB_INIT", 0.35, 1e-4, 2.0, "rad/s", "Initial gyro bias 1-sigma"),
        ParamSpec("EKF_GB_ALIGN", 2.0e-4, 1e-6, 2.0, "rad/s", "Gyro bias 1-sigma, 1 s still"),
        ParamSpec("EKF_AB_INIT", 0.3, 1e-4, 5.0, "m/s2", "Initial accel bias 1-sigma"),
        ParamSpec("EKF_POS_INIT", 3.0, 1e-3, 100.0, "m", "Initial position 1-sigma, no mocap"),
        ParamSpec("EKF_ALIGN_TIME", 1.0, 0.05, 30.0, "s", "Still time averaged for alignment"),
        ParamSpec("EKF_MAX_DT", 0.1, 0.005, 1.0, "s", "Longest IMU gap integrated; else realign"),
        ParamSpec("EKF_MAX_AGE", 0.3, 0.01, 5.0, "s", "Older measurements are dropped"),
    ),
    ParamGroup(
        ParamSpec("EKF_MOC_P_NOISE", 1e-3, 1e-4, 1.0, "m", "Mocap position 1-sigma"),
        ParamSpec("EKF_MOC_Y_NOISE", 2e-3, 1e-4, 1.0, "rad", "Mocap yaw 1-sigma"),
        ParamSpec("EKF_MOC_DELAY", 0.0, 0.0, 0.5, "s", "Mocap latency not in its t_us"),
        ParamSpec("EKF_MOC_GATE", 5.0, 1.0, 100.0, "SD", "Mocap innovation gate"),
        ParamSpec("EKF_MOC_TOUT", 0.5, 0.01, 10.0, "s", "Mocap age beyond which unhealthy"),
        ParamSpec("EKF_MAG_NOISE", 5e-3, 1e-5, 1.0, "gauss", "Magnetometer 1-sigma"),
        ParamSpec("EKF_MAG_GATE", 5.0, 1.0, 100.0, "SD", "Magnetometer innovation gate"),
        ParamSpec("EKF_RNG_NOISE", 2e-2, 1e-4, 1.0, "m", "Sonar 1-sigma (constant part)"),
        ParamSpec("EKF_RNG_SFE", 1e-2, 0.0, 0.5, "m/m", "Sonar 1-sigma per metre of range"),
        ParamSpec("EKF_RNG_GATE", 5.0, 1.0, 100.0, "SD", "Sonar innovation gate"),
        ParamSpec("EKF_RNG_MIN", 0.03, 0.0, 10.0, "m", "Shortest valid sonar range"),
        ParamSpec("EKF_RNG_MAX", 6.0, 0.1, 20.0, "m", "Longest valid sonar range"),
    ),
    ParamGroup(
        ParamSpec("EKF_CONV_POS", 0.05, 1e-4, 10.0, "m", "Converged: position 1-sigma below"),
        ParamSpec("EKF_CONV_ATT", 0.05, 1e-4, 1.0, "rad", "Converged: attitude 1-sigma below"),
        ParamSpec("EKF_CONV_GB", 0.02, 1e-5, 1.0, "rad/s", "Converged: gyro bias 1-sigma below"),
    ),
)

# Initial attitude 1-sigma after alignment beside the part the accel bias explains (that one is
# carried as a correlation, see _align). About the vertical: yaw from mocap to its noise, from the
# magnetometer to a few degrees of unmodelled iron. Tilt: the averaged accelerometer's white
# noise gives 0.02 deg over a second; 0.5 deg leaves room for a ground that is not quite still.
# (A generous 3 deg on tilt as well lets mm of mocap noise swing the tilt by degrees along the
# direction the ground phase cannot observe: measured 5.7 deg errors at take-off, NEES ~100.)
_ATT_INIT_SIGMA_RAD = np.deg2rad(3.0)
_TILT_INIT_SIGMA_RAD = np.deg2rad(0.5)
_VEL_INIT_SIGMA_MPS = 0.1  # aligned on the ground, at rest
# A measurement stamped later than the filter's time by more than this is a caller's clock error.
_FUTURE_TOLERANCE_US = 20_000
# Below cos(tilt) = 0.7 (45 deg) a downward sonar no longer sees the floor below the vehicle.
_SONAR_MIN_COS_TILT = 0.7
_NO_ARGS = np.zeros(0)


def make_core(form: str, *, compiled: bool, reference: bool = False) -> FilterCore:
    """The core of form ("ukf", "srukf", "ekf"): compiled (autopilot.estimation.compiled must
    be available) or numpy; reference: filterpy's stock UKF (numpy, form "ukf" only)."""
    if form not in FILTER_FORMS:
        raise ValueError(f"filter form {form!r} is not one of {FILTER_FORMS}")
    if reference and (form != "ukf" or compiled):
        raise ValueError("reference=True is filterpy's UKF (form 'ukf', numpy)")
    if compiled:
        from autopilot.estimation.compiled import CompiledCore

        return CompiledCore(form)
    from autopilot.estimation.numpy_core import NumpyCore

    return NumpyCore(form, reference)


@dataclass(frozen=True)
class Innovation:
    """One gated measurement update: innovation y (m,) and its covariance S (m, m), in the
    measurement's units (mocap: north, east, down m and yaw rad; mag gauss; sonar m), whether
    it was fused, and count, the number of gated updates of its kind so far (1 for the first)."""

    y: np.ndarray
    s: np.ndarray
    fused: bool
    count: int

    @property
    def nis(self) -> float:
        """Normalised innovation squared y^T S^-1 y (chi-square with m degrees of freedom)."""
        return float(self.y @ np.linalg.solve(self.s, self.y))


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x, shape (3, 3): _skew(a) @ b == np.cross(a, b)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _finite_vector(name: str, value: object, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,) or not all_finite(arr):
        raise ValueError(f"{name} must be a finite vector of shape ({size},), got {value!r}")
    return arr


def _imu_sample(gyro_frd_radps: object, accel_frd_mps2: object) -> np.ndarray:
    """(2, 3): gyro, accel, both checked finite (one array: half the checks' cost)."""
    try:
        imu = np.array((gyro_frd_radps, accel_frd_mps2), dtype=float)
        if imu.shape == (2, 3) and all_finite(imu):
            return imu
    except (TypeError, ValueError):
        pass
    # Name what is wrong.
    _finite_vector("gyro_frd_radps", gyro_frd_radps, 3)
    _finite_vector("accel_frd_mps2", accel_frd_mps2, 3)
    raise ValueError("gyro and accel must be finite vectors of shape (3,)")  # (not reached)


class NavigationFilter:
    """The estimator of one vehicle. All times are t_us of the autopilot's clock (int µs).

    Call predict with every IMU sample, the update_* methods with every measurement, nav_state()
    for the estimate. Until the ground alignment is done (`aligned`), predict only averages and the
    updates only feed the alignment (they return False).

    params: a Mapping with every name of ESTIMATION_PARAMS (a ParamRegistry works); re-read when
    its `revision` changes (every call, if it has none).
    form: the filter core on the same process and measurement models — "ukf" (unscented; the
    default), "srukf" (square-root unscented, van der Merwe & Wan; same results to rounding) or
    "ekf" (the extended Kalman filter baseline). None: EKF_FORM's (0, 1, 2), followed when it
    changes — at any instant, the estimate (x, P, q_ref) carries over to the new core unchanged.
    compiled: True the numba cores (an error when they cannot run here), False the numpy forms,
    None (default) compiled where autopilot.estimation.compiled is available, else numpy.
    reference: filterpy's unmodified UnscentedKalmanFilter with per-point functions (numpy, form
    "ukf"; same results as the others to rounding, far slower; for cross-checking).
    """

    def __init__(
        self,
        params: Mapping[str, float],
        *,
        form: str | None = None,
        compiled: bool | None = None,
        reference: bool = False,
    ) -> None:
        if form is not None and form not in FILTER_FORMS:
            raise ValueError(f"NavigationFilter: form {form!r} is not one of {FILTER_FORMS}")
        if reference and (form not in (None, "ukf") or compiled):
            raise ValueError("NavigationFilter: reference=True is filterpy's UKF (form 'ukf')")
        names = [spec.name for group in ESTIMATION_PARAMS for spec in group]
        missing = [n for n in names if n not in params]
        if missing:
            raise ValueError(f"NavigationFilter: parameters missing: {', '.join(missing)}")
        status = compiler_status()
        if compiled and not status.available:
            raise CompiledUnavailable(status)
        self._params = params
        self._names = names
        self._revision: object = object()
        self._p: dict[str, float] = {}
        self._fixed_form = "ukf" if reference else form
        self._reference = reference
        self._compiled = status.available and not reference if compiled is None else compiled
        self._compiled_required = bool(compiled)
        self._compiler = status
        self._core: FilterCore | None = None
        self._noise_key: tuple[float, ...] = ()
        self._noise: ProcessNoise | None = None
        self._events: list[Event] = []
        self._announce = True  # the core in use is told at the next sample

        self._alignment = GroundAlignment()
        self._aligned = False
        self._q_ref = np.array([1.0, 0.0, 0.0, 0.0])
        self._mag_ref_ned: np.ndarray | None = None
        self._t_us: int | None = None
        self._imu = np.array([np.zeros(3), -GRAVITY_NED_MPS2])  # the last sample: gyro, accel
        self._last_mocap_us: int | None = None
        self._ratios = {"mocap": 0.0, "mag": 0.0, "sonar": 0.0}
        self._rejected = {"mocap": 0, "mag": 0, "sonar": 0}
        # Per kind: the last gated update's (y, S, fused, count); Innovation made when asked.
        self._innovations: dict[str, tuple[np.ndarray, np.ndarray, bool, int]] = {}
        self.realignments = 0  # alignments restarted because of an IMU gap
        self.mocap_resets = 0  # positions taken from mocap on its return after a loss
        self._refresh_params()

    # -- parameters and the core ---------------------------------------------------------------

    def _refresh_params(self) -> None:
        revision = getattr(self._params, "revision", None)
        if revision is not None and revision == self._revision:
            return
        self._p = {n: float(self._params[n]) for n in self._names}
        self._revision = revision if revision is not None else object()
        form = self._fixed_form or FILTER_FORMS[round(self._p["EKF_FORM"])]
        if self._core is None or form != self._core.form:
            self._switch_core(form)

    def _switch_core(self, form: str) -> None:
        """Run `form` from now on, with the estimate the previous core had."""
        try:
            core = make_core(form, compiled=self._compiled, reference=self._reference)
        except CompiledUnavailable as exc:  # this platform cannot compile it: fly numpy
            if self._compiled_required:
                raise
            self._compiled, self._compiler = False, exc.status
            core = make_core(form, compiled=False)
        if self._core is not None:
            core.x, core.P = self._core.x.copy(), self._core.P.copy()
        self._core = core
        self._announce = True

    @property
    def form(self) -> str:
        """The filter core running: "ukf", "srukf" or "ekf"."""
        return self.core.form

    @property
    def implementation(self) -> str:
        """Which core runs and how, for people: e.g. "UKF compiled (numba 0.68.1)" or
        "SRUKF numpy (numba not installed)"."""
        core = self.core
        name = "UKF reference (filterpy)" if self._reference else core.form.upper()
        if core.compiled:
            return f"{name} compiled ({self._compiler.detail})"
        why = "" if self._reference or self._compiler.available else f" ({self._compiler.detail})"
        return f"{name} numpy{why}"

    def take_events(self) -> list[Event]:
        """Events since the last call (the core in use at the first sample and at every change),
        oldest first: the vehicle sends them as STATUSTEXT and keeps them in its flight log."""
        events, self._events = self._events, []
        return events

    def _tell_core(self, t_us: int) -> None:
        self._announce = False
        core = self.core
        severity = Severity.INFO if core.compiled or self._reference else Severity.NOTICE
        self._events.append(Event(t_us, severity, f"EKF: {self.implementation}"[:50]))

    @property
    def core(self) -> FilterCore:
        """The filter core running now (autopilot.estimation.cores)."""
        assert self._core is not None  # set in __init__
        return self._core

    def _process_noise(self, dt_s: float) -> ProcessNoise:
        """Q for dt_s and its factor, cached: dt and the noise parameters rarely change."""
        p = self._p
        key = (
            dt_s,
            p["EKF_GYR_NOISE"],
            p["EKF_ACC_NOISE"],
            p["EKF_GYR_B_NOISE"],
            p["EKF_ACC_B_NOISE"],
        )
        if key != self._noise_key or self._noise is None:
            q = process_noise(*key)
            self._noise, self._noise_key = ProcessNoise(q, np.ascontiguousarray(upper_sqrt(q))), key
        return self._noise

    # -- public API ---------------------------------------------------------------------------

    @property
    def aligned(self) -> bool:
        return self._aligned

    @property
    def t_us(self) -> int | None:
        """Time of the latest IMU sample taken (None before the first)."""
        return self._t_us

    @property
    def covariance(self) -> np.ndarray:
        """The filter covariance (15, 15), state layout of process_model (a copy)."""
        return self.core.P.copy()

    @property
    def state(self) -> np.ndarray:
        """The filter mean (15,) (attitude error is zero between calls), a copy."""
        return self.core.x.copy()

    def predict(self, t_us: int, gyro_frd_radps: object, accel_frd_mps2: object) -> None:
        """Take one IMU sample at t_us: gyro rad/s and specific force m/s^2, FRD, shape (3,)."""
        imu = _imu_sample(gyro_frd_radps, accel_frd_mps2)
        t_us = int(t_us)
        if self._t_us is not None and t_us <= self._t_us:
            raise ValueError(f"predict: t_us {t_us} not after the previous sample {self._t_us}")
        self._refresh_params()
        if self._announce:
            self._tell_core(t_us)
        if self._t_us is None:
            self._t_us, self._imu = t_us, imu
            return
        dt_s = (t_us - self._t_us) * 1e-6
        # The IMU gives point samples at the two ends of the interval: integrate their mean (the
        # trapezoid rule). Integrating the newest sample alone over the whole interval makes the
        # attitude lead the truth by half a sample (5 ms at 100 Hz: 6 mrad of yaw at 1.2 rad/s,
        # five times the mocap yaw noise; measured in SITL, docs/estimation.md).
        gyro_mean, accel_mean = 0.5 * (self._imu + imu)
        self._t_us, self._imu = t_us, imu
        gyro, accel = imu
        if dt_s > self._p["EKF_MAX_DT"]:
            # Integrating the IMU over a long gap would corrupt the attitude silently: start
            # a fresh ground alignment instead (in flight this leaves the estimate unhealthy).
            self._restart_alignment()
            return
        if not self._aligned:
            self._alignment.add_imu(accel, gyro, dt_s)
            if self._alignment.ready(self._p["EKF_ALIGN_TIME"]):
                self._align()
            return

        self._q_ref = self.core.predict(
            self._q_ref, gyro_mean, accel_mean, dt_s, self._process_noise(dt_s)
        )

    def update_mocap(self, t_us: int, pos_ned_m: object, q_ned_frd: object) -> bool:
        """Fuse a mocap pose (arena NED position m, attitude [w,x,y,z]) captured at t_us; only
        its yaw is used for the attitude. True when fused.

        t_us should be the capture time (the runtime passes the mocap stamp when it is
        plausible); the pose is compared with the state taken back to then. When the caller
        can only give arrival times, EKF_MOC_DELAY adds the known capture-to-arrival latency.
        """
        pos = _finite_vector("pos_ned_m", pos_ned_m, 3)
        q = _finite_vector("q_ned_frd", q_ned_frd, 4)
        w, x, y, z = q.tolist()
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if norm < 1e-6:
            raise ValueError("q_ned_frd must be a non-zero quaternion")
        age_s = self._measurement_age_s(t_us)
        if not self._aligned:
            self._alignment.note_mocap(pos, quat_normalize(q))
            return False
        if age_s is None or age_s > self._p["EKF_MAX_AGE"]:
            return False
        latency_s = age_s + self._p["EKF_MOC_DELAY"]
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        yaw_meas = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))  # yaw_from_quat
        p_var = self._p["EKF_MOC_P_NOISE"] ** 2
        y_var = self._p["EKF_MOC_Y_NOISE"] ** 2
        gx, gy, gz = self._imu[0].tolist()
        fused = self._fuse(
            MOCAP,
            np.array([*pos.tolist(), 0.0]),
            np.array([p_var, p_var, p_var, y_var]),
            self._p["EKF_MOC_GATE"],
            np.array([yaw_meas, latency_s, gx, gy, gz]),
        )
        if not fused and not self._mocap_fresh():
            # Mocap is back after a loss, and the dead-reckoned position has left the gate:
            # gating every sample out from now on would never recover. Take the position from
            # mocap instead (PX4's reset on re-acquisition), at the time it was captured.
            self._reset_position(pos + self.core.x[VEL] * latency_s, p_var)
            fused = True
        if fused:
            self._last_mocap_us = int(t_us)
        return fused

    def _reset_position(self, pos_ned_m: np.ndarray, var_m2: float) -> None:
        """Set the position to pos_ned_m with variance var_m2 per axis, uncorrelated with the
        rest of the state (a reset, counted in mocap_resets)."""
        core = self.core
        p = core.P.copy()
        p[POS, :] = 0.0
        p[:, POS] = 0.0
        p[POS, POS] = np.eye(3) * var_m2
        x = core.x.copy()
        x[POS] = pos_ned_m
        core.x, core.P = x, p
        self.mocap_resets += 1

    def update_mag(self, t_us: int, mag_frd_gauss: object) -> bool:
        """Fuse a magnetometer sample (body field, gauss) taken at t_us. True when fused.

        One yaw source at a time: while mocap is fresh (fused within EKF_MOC_TOUT) the
        magnetometer is not fused. The reference field is learned at alignment with the tilt of
        the averaged accelerometer, which carries the accel bias over g (not separable on the
        ground); fused beside mocap, the three-axis field would pin the tilt to that alignment
        error and fight the mocap yaw, while adding nothing mocap does not already give.
        """
        mag = _finite_vector("mag_frd_gauss", mag_frd_gauss, 3)
        age_s = self._measurement_age_s(t_us)
        if not self._aligned:
            self._alignment.add_mag(mag)
            return False
        if self._mag_ref_ned is None or age_s is None or age_s > self._p["EKF_MAX_AGE"]:
            return False
        if self._mocap_fresh():
            return False
        return self._fuse(
            MAG,
            mag,
            np.full(3, self._p["EKF_MAG_NOISE"] ** 2),
            self._p["EKF_MAG_GATE"],
            self._mag_ref_ned,
        )

    def update_sonar(self, t_us: int, range_m: float) -> bool:
        """Fuse a sonar slant range (m, along body down) taken at t_us. False when not fused:
        before alignment, out of the valid range, too tilted, stale, or gated out."""
        range_m = float(range_m)
        if not np.isfinite(range_m):
            raise ValueError(f"range_m must be finite, got {range_m!r}")
        age_s = self._measurement_age_s(t_us)
        if not self._aligned or age_s is None or age_s > self._p["EKF_MAX_AGE"]:
            return False
        # A reading at the maximum range is what some rangefinders say for "no echo": not a
        # height (fusing it would pull the altitude up to the sensor's limit).
        if not self._p["EKF_RNG_MIN"] <= range_m < self._p["EKF_RNG_MAX"]:
            return False
        _w, qx, qy, _z = self._q_ref
        if 1.0 - 2.0 * (qx * qx + qy * qy) < _SONAR_MIN_COS_TILT:  # R_ned_frd[2, 2]: cos(tilt)
            return False
        sigma = self._p["EKF_RNG_NOISE"] + self._p["EKF_RNG_SFE"] * range_m
        return self._fuse(
            SONAR, np.array([range_m]), np.array([sigma**2]), self._p["EKF_RNG_GATE"], _NO_ARGS
        )

    def innovation(self, kind: str) -> Innovation | None:
        """The last update of kind ("mocap", "mag", "sonar") that reached the gate (None before
        the first); see Innovation."""
        if kind not in self._ratios:
            raise ValueError(f"innovation: kind {kind!r} is not one of {tuple(self._ratios)}")
        last = self._innovations.get(kind)
        return None if last is None else Innovation(*last)

    def nav_state(self) -> NavState:
        """The estimate at the latest IMU sample's time (zeros and infinite variances before
        alignment)."""
        t_us = 0 if self._t_us is None else self._t_us
        if not self._aligned:
            q0 = np.array([1.0, 0.0, 0.0, 0.0])
            return NavState(t_us, np.zeros(3), np.zeros(3), q0, np.zeros(3), np.zeros(3))
        x, p = self.core.x, self.core.P
        q = self._q_ref.copy()
        r_ned_frd = quat_to_rotmat(q)
        accel_ned = r_ned_frd @ (self._imu[1] - x[ACCEL_BIAS]) + GRAVITY_NED_MPS2
        # Body-axis attitude-error covariance seen about the NED axes: the third is yaw's.
        att_cov_ned = r_ned_frd @ p[ATT, ATT] @ r_ned_frd.T
        var = p.diagonal()  # a read-only view, shared with _health
        return NavState(
            t_us=t_us,
            pos_ned_m=x[POS].copy(),
            vel_ned_mps=x[VEL].copy(),
            q_ned_frd=q,
            euler_rad=quat_to_euler(q),
            omega_frd_radps=self._imu[0] - x[GYRO_BIAS],
            accel_ned_mps2=accel_ned,
            gyro_bias_radps=x[GYRO_BIAS].copy(),
            accel_bias_mps2=x[ACCEL_BIAS].copy(),
            pos_var_m2=var[POS].copy(),
            vel_var_m2ps2=var[VEL].copy(),
            att_var_rad2=att_cov_ned.diagonal().copy(),
            health=self._health(var),
        )

    # -- internals ----------------------------------------------------------------------------

    def _measurement_age_s(self, t_us: int) -> float | None:
        """Seconds from the measurement's t_us to the filter's time (None before any IMU)."""
        if self._t_us is None:
            return None
        t_us = int(t_us)
        if t_us > self._t_us + _FUTURE_TOLERANCE_US:
            raise ValueError(
                f"measurement t_us {t_us} is later than the filter's time {self._t_us}"
            )
        return max(self._t_us - t_us, 0) * 1e-6

    def _mocap_fresh(self) -> bool:
        if self._last_mocap_us is None or self._t_us is None:
            return False
        return (self._t_us - self._last_mocap_us) * 1e-6 < self._p["EKF_MOC_TOUT"]

    def _fuse(
        self, kind: int, z: np.ndarray, r_diag: np.ndarray, gate_sd: float, args: np.ndarray
    ) -> bool:
        """One gated update of kind (cores.MOCAP, MAG, SONAR) with measurement variances r_diag
        and the measurement function's args (autopilot.estimation.kernels); True when fused."""
        core = self.core
        fused, ratio, self._q_ref = core.fuse(kind, z, r_diag, gate_sd, self._q_ref, args)
        name = KIND_NAMES[kind]
        self._ratios[name] = ratio
        previous = self._innovations.get(name)
        count = 1 if previous is None else previous[3] + 1
        self._innovations[name] = (core.y, core.S, fused, count)
        if not fused:
            self._rejected[name] += 1
        return fused

    def _align(self) -> None:
        result = self._alignment.result()
        self._q_ref = result.q_ned_frd
        self._mag_ref_ned = result.mag_ref_ned_gauss
        x = np.zeros(STATE_DIM)
        x[POS] = result.pos_ned_m
        x[GYRO_BIAS] = result.gyro_bias_radps
        pos_sigma = self._p["EKF_MOC_P_NOISE"] if result.pos_known else self._p["EKF_POS_INIT"]
        # The still average of the gyro is its bias, to the standard error of a mean of white
        # noise, falling as 1 / sqrt(T) (EKF_GB_ALIGN after 1 s; see the tuning note at the top);
        # never looser than the turn-on prior EKF_GB_INIT.
        gyro_bias_var = min(
            self._p["EKF_GB_ALIGN"] ** 2 / max(result.duration_s, 1e-3),
            self._p["EKF_GB_INIT"] ** 2,
        )
        ab_var = self._p["EKF_AB_INIT"] ** 2
        p0 = np.diag(
            np.concatenate(
                (
                    np.full(3, pos_sigma**2),
                    np.full(3, _VEL_INIT_SIGMA_MPS**2),
                    np.zeros(3),
                    np.full(3, gyro_bias_var),
                    np.full(3, ab_var),
                )
            )
        )
        # The tilt was taken from the biased accelerometer, so its error is the accel bias seen
        # as gravity: with a the averaged specific-force direction (body), δθ = (a × b_a) / g.
        # Left uncorrelated (as before), the filter treats tilt and horizontal accel bias — one
        # unobservable direction on the ground — as independent, and its mean wanders along that
        # direction beyond its own 1-sigma at take-off (measured: 4 deg, NEES 40-60).
        up_frd = quat_to_rotmat(result.q_ned_frd).T @ np.array([0.0, 0.0, -1.0])
        m = _skew(up_frd) / GRAVITY_NED_MPS2[2]
        along_up = np.outer(up_frd, up_frd)
        p0[ATT, ATT] = (
            ab_var * (m @ m.T)
            + _TILT_INIT_SIGMA_RAD**2 * (np.eye(3) - along_up)
            + _ATT_INIT_SIGMA_RAD**2 * along_up
        )
        p0[ATT, ACCEL_BIAS] = ab_var * m
        p0[ACCEL_BIAS, ATT] = ab_var * m.T
        self.core.x = x
        self.core.P = p0
        self._aligned = True

    def _restart_alignment(self) -> None:
        self._aligned = False
        self._alignment.restart()
        self._last_mocap_us = None
        self.realignments += 1

    def _health(self, var: np.ndarray) -> EstimatorHealth:
        """var: the covariance's diagonal."""
        pos_sigma = float(np.sqrt(var[POS].max()))
        att_sigma = float(np.sqrt(var[ATT].max()))
        gb_sigma = float(np.sqrt(var[GYRO_BIAS].max()))
        converged = (
            self._aligned
            and pos_sigma < self._p["EKF_CONV_POS"]
            and att_sigma < self._p["EKF_CONV_ATT"]
            and gb_sigma < self._p["EKF_CONV_GB"]
        )
        if self._last_mocap_us is None or self._t_us is None:
            mocap_age_s = float("inf")
        else:
            mocap_age_s = max(self._t_us - self._last_mocap_us, 0) * 1e-6
        # A non-finite covariance shows on its diagonal or spreads there within a step.
        finite = all_finite(self.core.x) and all_finite(var)
        return EstimatorHealth(
            converged=converged,
            mocap_ratio=self._ratios["mocap"],
            mag_ratio=self._ratios["mag"],
            sonar_ratio=self._ratios["sonar"],
            mocap_rejected=self._rejected["mocap"],
            mag_rejected=self._rejected["mag"],
            sonar_rejected=self._rejected["sonar"],
            mocap_age_s=mocap_age_s,
            healthy=converged and finite and mocap_age_s < self._p["EKF_MOC_TOUT"],
        )
