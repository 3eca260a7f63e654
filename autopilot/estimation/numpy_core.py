"""The numpy forms of the filter core (autopilot.estimation.cores): filterpy's stock UKF (the
reference), the batch UKF, the square-root UKF and the EKF, with the navigation filter's fold and
gate around them. The fallback where the compiled cores cannot run, and their cross-check."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from autopilot.estimation import measurements as meas
from autopilot.estimation.batch_ukf import BatchUkf, FastMerweSigmaPoints, row_wise
from autopilot.estimation.cores import (
    MAG,
    MERWE_ALPHA,
    MERWE_BETA,
    MERWE_KAPPA,
    MOCAP,
    ProcessNoise,
)
from autopilot.estimation.ekf import ExtendedKf
from autopilot.estimation.process_model import (
    ATT,
    GYRO_BIAS,
    STATE_DIM,
    propagate_reference,
    propagate_sigmas,
)
from autopilot.estimation.sqrt_ukf import SquareRootUkf
from flightcore.rotation import quat_from_rotvec, quat_multiply, quat_normalize


def _points(
    kind: type[MerweScaledSigmaPoints] = MerweScaledSigmaPoints,
) -> MerweScaledSigmaPoints:
    return kind(STATE_DIM, alpha=MERWE_ALPHA, beta=MERWE_BETA, kappa=MERWE_KAPPA)


def _hx_args(kind: int, q_ref: np.ndarray, args: np.ndarray) -> dict[str, object]:
    """The keyword arguments of the numpy measurement function of kind, from the kernels' args."""
    if kind == MOCAP:
        return {
            "q_ref": q_ref,
            "yaw_meas_rad": float(args[0]),
            "latency_s": float(args[1]),
            "gyro_frd_radps": args[2:5],
        }
    if kind == MAG:
        return {"q_ref": q_ref, "mag_ref_ned_gauss": args[0:3]}
    return {"q_ref": q_ref}


_BATCH_HX = (meas.mocap_h, meas.mag_h, meas.sonar_h)


class NumpyCore:
    """The numpy forms: BatchUkf ("ukf"), filterpy's stock UKF (reference), SquareRootUkf
    ("srukf"), ExtendedKf ("ekf"), with the navigation filter's fold and gate around them."""

    compiled = False

    def __init__(self, form: str, reference: bool = False) -> None:
        self.form = form
        self.reference = reference
        self._filter: UnscentedKalmanFilter | SquareRootUkf | ExtendedKf
        self._hx: tuple[Callable[..., np.ndarray], ...] = _BATCH_HX
        if form == "srukf":
            self._filter = SquareRootUkf(STATE_DIM, _points(), propagate_sigmas)
        elif form == "ekf":
            self._filter = ExtendedKf(STATE_DIM, propagate_sigmas)
        elif reference:
            self._filter = UnscentedKalmanFilter(
                STATE_DIM,
                meas.MOCAP_DIM,
                0.01,
                row_wise(meas.mocap_h, False),
                row_wise(propagate_sigmas, True),
                _points(),
            )
            self._hx = tuple(row_wise(fn, False) for fn in _BATCH_HX)
        else:
            self._filter = BatchUkf(
                STATE_DIM,
                meas.MOCAP_DIM,
                0.01,
                meas.mocap_h,
                propagate_sigmas,
                _points(FastMerweSigmaPoints),
            )

    @property
    def x(self) -> np.ndarray:
        return self._filter.x

    @x.setter
    def x(self, value: np.ndarray) -> None:
        self._filter.x = np.array(value, dtype=float)

    @property
    def P(self) -> np.ndarray:
        return self._filter.P

    @P.setter
    def P(self, value: np.ndarray) -> None:
        self._filter.P = np.array(value, dtype=float)

    @property
    def y(self) -> np.ndarray:
        return np.array(self._filter.y, dtype=float)

    @property
    def S(self) -> np.ndarray:
        return np.array(self._filter.S, dtype=float)

    def predict(
        self,
        q_ref: np.ndarray,
        gyro_frd_radps: np.ndarray,
        accel_frd_mps2: np.ndarray,
        dt_s: float,
        noise: ProcessNoise,
    ) -> np.ndarray:
        f = self._filter
        q_ref_next = propagate_reference(q_ref, gyro_frd_radps, f.x[GYRO_BIAS], dt_s)
        f.Q = noise.q
        f.predict(
            dt=dt_s,
            q_ref=q_ref,
            q_ref_next=q_ref_next,
            gyro_frd_radps=gyro_frd_radps,
            accel_frd_mps2=accel_frd_mps2,
        )
        return self._fold(q_ref_next)

    def fuse(
        self,
        kind: int,
        z: np.ndarray,
        r_diag: np.ndarray,
        gate_sd: float,
        q_ref: np.ndarray,
        args: np.ndarray,
    ) -> tuple[bool, float, np.ndarray]:
        f = self._filter
        saved = (f.x.copy(), f.P.copy())
        if isinstance(f, UnscentedKalmanFilter):
            # filterpy updates from sigmas_f; the fold moved x since predict drew them.
            f.sigmas_f = f.points_fn.sigma_points(f.x, f.P)
        f.update(z, R=np.diag(r_diag), hx=self._hx[kind], **_hx_args(kind, q_ref, args))
        ratio = float(np.max(f.y**2 / (gate_sd**2 * np.diag(f.S))))
        if not ratio <= 1.0:  # NaN too
            f.x, f.P = saved
            return False, ratio, q_ref
        return True, ratio, self._fold(q_ref)

    def _fold(self, q_ref: np.ndarray) -> np.ndarray:
        """The USQUE reset: the mean attitude error into q_ref, P symmetrised."""
        f = self._filter
        q_ref = quat_normalize(quat_multiply(q_ref, quat_from_rotvec(f.x[ATT])))
        f.x[ATT] = 0.0
        if not isinstance(f, SquareRootUkf):  # its U^T U is symmetric by construction
            f.P = 0.5 * (f.P + f.P.T)
        return q_ref
