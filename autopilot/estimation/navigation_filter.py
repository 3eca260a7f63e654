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
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from autopilot.estimation import measurements as meas
from autopilot.estimation.alignment import GroundAlignment
from autopilot.estimation.batch_ukf import BatchUkf, FastMerweSigmaPoints, row_wise
from autopilot.estimation.ekf import ExtendedKf
from autopilot.estimation.process_model import (
    ACCEL_BIAS,
    ATT,
    GRAVITY_NED_MPS2,
    GYRO_BIAS,
    POS,
    STATE_DIM,
    VEL,
    process_noise,
    propagate_reference,
    propagate_sigmas,
)
from autopilot.estimation.sqrt_ukf import SquareRootUkf
from autopilot.nav_state import EstimatorHealth, NavState
from autopilot.params import ParamGroup, ParamSpec
from flightcore.rotation import (
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_euler,
    quat_to_rotmat,
    yaw_from_quat,
)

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
# The filter cores NavigationFilter can run (see its docstring).
FILTER_FORMS = ("ukf", "srukf", "ekf")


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
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite vector of shape ({size},), got {value!r}")
    return arr


class NavigationFilter:
    """The estimator of one vehicle. All times are t_us of the autopilot's clock (int µs).

    Call predict with every IMU sample, the update_* methods with every measurement, nav_state()
    for the estimate. Until the ground alignment is done (`aligned`), predict only averages and the
    updates only feed the alignment (they return False).

    params: a Mapping with every name of ESTIMATION_PARAMS (a ParamRegistry works); re-read when
    its `revision` changes (every call, if it has none).
    reference: use filterpy's unmodified UnscentedKalmanFilter with per-point functions instead
    of the batch form (same results, several times slower; for cross-checking).
    form: the filter core on the same process and measurement models — "ukf" (filterpy's UKF
    with all sigma points propagated in one array call; the flying default), "srukf" (the
    square-root UKF of autopilot.estimation.sqrt_ukf, same results to rounding) or "ekf" (the
    extended Kalman filter baseline of autopilot.estimation.ekf). reference needs form "ukf".
    """

    def __init__(
        self, params: Mapping[str, float], *, reference: bool = False, form: str = "ukf"
    ) -> None:
        if form not in FILTER_FORMS:
            raise ValueError(f"NavigationFilter: form {form!r} is not one of {FILTER_FORMS}")
        if reference and form != "ukf":
            raise ValueError("NavigationFilter: reference=True is filterpy's UKF (form 'ukf')")
        names = [spec.name for group in ESTIMATION_PARAMS for spec in group]
        missing = [n for n in names if n not in params]
        if missing:
            raise ValueError(f"NavigationFilter: parameters missing: {', '.join(missing)}")
        self._params = params
        self._names = names
        self._revision: object = object()
        self._p: dict[str, float] = {}
        self._refresh_params()

        self.form = form
        self._ukf: UnscentedKalmanFilter | SquareRootUkf | ExtendedKf
        self._wrap = lambda fn: fn
        if form == "srukf":
            merwe = MerweScaledSigmaPoints(STATE_DIM, alpha=1.0, beta=2.0, kappa=0.0)
            self._ukf = SquareRootUkf(STATE_DIM, merwe, propagate_sigmas)
        elif form == "ekf":
            self._ukf = ExtendedKf(STATE_DIM, propagate_sigmas)
        elif reference:
            points = MerweScaledSigmaPoints(STATE_DIM, alpha=1.0, beta=2.0, kappa=0.0)
            self._ukf = UnscentedKalmanFilter(
                STATE_DIM,
                meas.MOCAP_DIM,
                0.01,
                row_wise(meas.mocap_h, False),
                row_wise(propagate_sigmas, True),
                points,
            )
            self._wrap = lambda fn: row_wise(fn, False)
        else:
            points = FastMerweSigmaPoints(STATE_DIM, alpha=1.0, beta=2.0, kappa=0.0)
            self._ukf = BatchUkf(
                STATE_DIM, meas.MOCAP_DIM, 0.01, meas.mocap_h, propagate_sigmas, points
            )
        self._hx_mocap = self._wrap(meas.mocap_h)
        self._hx_mag = self._wrap(meas.mag_h)
        self._hx_sonar = self._wrap(meas.sonar_h)

        self._alignment = GroundAlignment()
        self._aligned = False
        self._q_ref = np.array([1.0, 0.0, 0.0, 0.0])
        self._mag_ref_ned: np.ndarray | None = None
        self._t_us: int | None = None
        self._sigmas_fresh = False
        self._gyro = np.zeros(3)
        self._accel = -GRAVITY_NED_MPS2.copy()
        self._last_mocap_us: int | None = None
        self._ratios = {"mocap": 0.0, "mag": 0.0, "sonar": 0.0}
        self._rejected = {"mocap": 0, "mag": 0, "sonar": 0}
        self._innovations: dict[str, Innovation] = {}
        self.realignments = 0  # alignments restarted because of an IMU gap
        self.mocap_resets = 0  # positions taken from mocap on its return after a loss

    # -- parameters ---------------------------------------------------------------------------

    def _refresh_params(self) -> None:
        revision = getattr(self._params, "revision", None)
        if revision is not None and revision == self._revision:
            return
        self._p = {n: float(self._params[n]) for n in self._names}
        self._revision = revision if revision is not None else object()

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
        return self._ukf.P.copy()

    @property
    def state(self) -> np.ndarray:
        """The filter mean (15,) (attitude error is zero between calls), a copy."""
        return self._ukf.x.copy()

    def predict(self, t_us: int, gyro_frd_radps: object, accel_frd_mps2: object) -> None:
        """Take one IMU sample at t_us: gyro rad/s and specific force m/s^2, FRD, shape (3,)."""
        gyro = _finite_vector("gyro_frd_radps", gyro_frd_radps, 3)
        accel = _finite_vector("accel_frd_mps2", accel_frd_mps2, 3)
        t_us = int(t_us)
        if self._t_us is not None and t_us <= self._t_us:
            raise ValueError(f"predict: t_us {t_us} not after the previous sample {self._t_us}")
        self._refresh_params()
        if self._t_us is None:
            self._t_us, self._gyro, self._accel = t_us, gyro, accel
            return
        dt_s = (t_us - self._t_us) * 1e-6
        # The IMU gives point samples at the two ends of the interval: integrate their mean (the
        # trapezoid rule). Integrating the newest sample alone over the whole interval makes the
        # attitude lead the truth by half a sample (5 ms at 100 Hz: 6 mrad of yaw at 1.2 rad/s,
        # five times the mocap yaw noise; measured in SITL, docs/estimation.md).
        gyro_mean = 0.5 * (self._gyro + gyro)
        accel_mean = 0.5 * (self._accel + accel)
        self._t_us, self._gyro, self._accel = t_us, gyro, accel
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

        ukf = self._ukf
        q_ref_next = propagate_reference(self._q_ref, gyro_mean, ukf.x[GYRO_BIAS], dt_s)
        ukf.Q = process_noise(
            dt_s,
            self._p["EKF_GYR_NOISE"],
            self._p["EKF_ACC_NOISE"],
            self._p["EKF_GYR_B_NOISE"],
            self._p["EKF_ACC_B_NOISE"],
        )
        ukf.predict(
            dt=dt_s,
            q_ref=self._q_ref,
            q_ref_next=q_ref_next,
            gyro_frd_radps=gyro_mean,
            accel_frd_mps2=accel_mean,
        )
        self._q_ref = q_ref_next
        self._fold_attitude()

    def update_mocap(self, t_us: int, pos_ned_m: object, q_ned_frd: object) -> bool:
        """Fuse a mocap pose (arena NED position m, attitude [w,x,y,z]) captured at t_us; only
        its yaw is used for the attitude. True when fused.

        t_us should be the capture time (the runtime passes the mocap stamp when it is
        plausible); the pose is compared with the state taken back to then. When the caller
        can only give arrival times, EKF_MOC_DELAY adds the known capture-to-arrival latency.
        """
        pos = _finite_vector("pos_ned_m", pos_ned_m, 3)
        q = _finite_vector("q_ned_frd", q_ned_frd, 4)
        if np.linalg.norm(q) < 1e-6:
            raise ValueError("q_ned_frd must be a non-zero quaternion")
        q = quat_normalize(q)
        age_s = self._measurement_age_s(t_us)
        if not self._aligned:
            self._alignment.note_mocap(pos, q)
            return False
        if age_s is None or age_s > self._p["EKF_MAX_AGE"]:
            return False
        latency_s = age_s + self._p["EKF_MOC_DELAY"]
        yaw_meas = float(yaw_from_quat(q))
        p_sigma = self._p["EKF_MOC_P_NOISE"]
        y_sigma = self._p["EKF_MOC_Y_NOISE"]
        r = np.diag([p_sigma**2] * 3 + [y_sigma**2])
        z = np.concatenate((pos, [0.0]))
        fused = self._fuse(
            "mocap",
            z,
            r,
            self._p["EKF_MOC_GATE"],
            self._hx_mocap,
            q_ref=self._q_ref,
            yaw_meas_rad=yaw_meas,
            latency_s=latency_s,
            gyro_frd_radps=self._gyro,
        )
        if not fused and not self._mocap_fresh():
            # Mocap is back after a loss, and the dead-reckoned position has left the gate:
            # gating every sample out from now on would never recover. Take the position from
            # mocap instead (PX4's reset on re-acquisition), at the time it was captured.
            self._reset_position(pos + self._ukf.x[VEL] * latency_s, p_sigma**2)
            fused = True
        if fused:
            self._last_mocap_us = int(t_us)
        return fused

    def _reset_position(self, pos_ned_m: np.ndarray, var_m2: float) -> None:
        """Set the position to pos_ned_m with variance var_m2 per axis, uncorrelated with the
        rest of the state (a reset, counted in mocap_resets)."""
        ukf = self._ukf
        p = ukf.P
        p[POS, :] = 0.0
        p[:, POS] = 0.0
        p[POS, POS] = np.eye(3) * var_m2
        x = ukf.x.copy()
        x[POS] = pos_ned_m
        ukf.x, ukf.P = x, p
        self._sigmas_fresh = False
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
        r = np.eye(3) * self._p["EKF_MAG_NOISE"] ** 2
        return self._fuse(
            "mag",
            mag,
            r,
            self._p["EKF_MAG_GATE"],
            self._hx_mag,
            q_ref=self._q_ref,
            mag_ref_ned_gauss=self._mag_ref_ned,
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
        if quat_to_rotmat(self._q_ref)[2, 2] < _SONAR_MIN_COS_TILT:
            return False
        sigma = self._p["EKF_RNG_NOISE"] + self._p["EKF_RNG_SFE"] * range_m
        return self._fuse(
            "sonar",
            np.array([range_m]),
            np.array([[sigma**2]]),
            self._p["EKF_RNG_GATE"],
            self._hx_sonar,
            q_ref=self._q_ref,
        )

    def innovation(self, kind: str) -> Innovation | None:
        """The last update of kind ("mocap", "mag", "sonar") that reached the gate (None before
        the first); see Innovation."""
        if kind not in self._ratios:
            raise ValueError(f"innovation: kind {kind!r} is not one of {tuple(self._ratios)}")
        return self._innovations.get(kind)

    def nav_state(self) -> NavState:
        """The estimate at the latest IMU sample's time (zeros and infinite variances before
        alignment)."""
        t_us = 0 if self._t_us is None else self._t_us
        if not self._aligned:
            q0 = np.array([1.0, 0.0, 0.0, 0.0])
            return NavState(t_us, np.zeros(3), np.zeros(3), q0, np.zeros(3), np.zeros(3))
        x, p = self._ukf.x, self._ukf.P
        q = self._q_ref.copy()
        r_ned_frd = quat_to_rotmat(q)
        accel_ned = r_ned_frd @ (self._accel - x[ACCEL_BIAS]) + GRAVITY_NED_MPS2
        # Body-axis attitude-error covariance seen about the NED axes: the third is yaw's.
        att_cov_ned = r_ned_frd @ p[ATT, ATT] @ r_ned_frd.T
        return NavState(
            t_us=t_us,
            pos_ned_m=x[POS].copy(),
            vel_ned_mps=x[VEL].copy(),
            q_ned_frd=q,
            euler_rad=quat_to_euler(q),
            omega_frd_radps=self._gyro - x[GYRO_BIAS],
            accel_ned_mps2=accel_ned,
            gyro_bias_radps=x[GYRO_BIAS].copy(),
            accel_bias_mps2=x[ACCEL_BIAS].copy(),
            pos_var_m2=np.diag(p)[POS].copy(),
            vel_var_m2ps2=np.diag(p)[VEL].copy(),
            att_var_rad2=np.diag(att_cov_ned).copy(),
            health=self._health(),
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
        self,
        kind: str,
        z: np.ndarray,
        r: np.ndarray,
        gate_sd: float,
        hx: Callable[..., np.ndarray],
        **hx_args: object,
    ) -> bool:
        ukf = self._ukf
        if isinstance(ukf, SquareRootUkf | ExtendedKf):
            saved = ukf.save()
        else:
            if not self._sigmas_fresh:
                ukf.sigmas_f = ukf.points_fn.sigma_points(ukf.x, ukf.P)
            saved = (ukf.x.copy(), ukf.P.copy())
        ukf.update(z, R=r, hx=hx, **hx_args)
        ratio = float(np.max(ukf.y**2 / (gate_sd**2 * np.diag(ukf.S))))
        self._ratios[kind] = ratio
        fused = ratio <= 1.0  # False also for NaN
        previous = self._innovations.get(kind)
        self._innovations[kind] = Innovation(
            np.array(ukf.y, dtype=float),
            np.array(ukf.S, dtype=float),
            fused,
            1 if previous is None else previous.count + 1,
        )
        if not fused:
            if isinstance(ukf, SquareRootUkf | ExtendedKf):
                ukf.restore(saved)
            else:
                ukf.x, ukf.P = saved
                self._sigmas_fresh = True  # sigmas_f still belong to (x_before, P_before)
            self._rejected[kind] += 1
            return False
        self._fold_attitude()
        return True

    def _fold_attitude(self) -> None:
        """Move the mean attitude error into q_ref (the USQUE reset) and symmetrise P."""
        ukf = self._ukf
        self._q_ref = quat_normalize(quat_multiply(self._q_ref, quat_from_rotvec(ukf.x[ATT])))
        ukf.x[ATT] = 0.0
        if not isinstance(ukf, SquareRootUkf):  # its U^T U is symmetric by construction
            ukf.P = 0.5 * (ukf.P + ukf.P.T)
        # predict() leaves sigmas drawn from its own (x, P); the attitude reset moves x, so every
        # update redraws them.
        self._sigmas_fresh = False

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
        self._ukf.x = x
        self._ukf.P = p0
        self._sigmas_fresh = False
        self._aligned = True

    def _restart_alignment(self) -> None:
        self._aligned = False
        self._alignment.restart()
        self._last_mocap_us = None
        self.realignments += 1

    def _health(self) -> EstimatorHealth:
        p = self._ukf.P
        var = np.diag(p)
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
        finite = bool(np.isfinite(self._ukf.x).all() and np.isfinite(var).all())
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
