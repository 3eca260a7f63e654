"""The filter cores NavigationFilter runs, behind one interface: the numpy forms (filterpy's
reference, the batch UKF, the square-root UKF, the EKF) and their compiled twins
(autopilot.estimation.compiled), chosen by `make_core`.

A core carries x (15,) and P (15, 15) and does the two steps of the navigation filter with the
reference attitude q_ref carried beside it (process_model's USQUE layout):

    q_ref = core.predict(q_ref, gyro_frd_radps, accel_frd_mps2, dt_s, noise)
    fused, ratio, q_ref = core.fuse(kind, z, r_diag, gate_sd, q_ref, args)

Each step ends with the attitude fold (the mean δθ moved into q_ref, P symmetrised). fuse gates
(ratio = max y_i^2 / (gate^2 S_ii); fused when <= 1) and leaves x and P as they were when it
does not fuse; y and S of its last call are kept either way. kind and args are those of
autopilot.estimation.kernels (MOCAP, MAG, SONAR). Every core's state is the same (x, P), so a
running filter can change its core at any instant without losing its estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from autopilot.estimation import measurements as meas
from autopilot.estimation.batch_ukf import BatchUkf, FastMerweSigmaPoints, row_wise
from autopilot.estimation.ekf import ExtendedKf
from autopilot.estimation.process_model import (
    ATT,
    GYRO_BIAS,
    STATE_DIM,
    propagate_reference,
    propagate_sigmas,
)
from autopilot.estimation.sqrt_ukf import SquareRootUkf
from autopilot.rotation import quat_from_rotvec, quat_multiply, quat_normalize

# The filter cores NavigationFilter can run; EKF_FORM is the index into this tuple.
FILTER_FORMS = ("ukf", "srukf", "ekf")
MOCAP, MAG, SONAR = 0, 1, 2  # measurement kinds (autopilot.estimation.kernels)
KIND_NAMES = ("mocap", "mag", "sonar")


def merwe_points(sigma_points: type[MerweScaledSigmaPoints] = MerweScaledSigmaPoints) -> Any:
    """The Van der Merwe scaled points of every unscented core: alpha 1, beta 2, kappa 0 (all
    weights non-negative: see navigation_filter)."""
    return sigma_points(STATE_DIM, alpha=1.0, beta=2.0, kappa=0.0)


@dataclass(frozen=True)
class ProcessNoise:
    """Q (15, 15) for one step and its upper factor (P = U^T U), for the square-root cores."""

    q: np.ndarray
    q_upper: np.ndarray


class FilterCore(Protocol):
    form: str
    compiled: bool
    x: np.ndarray
    P: np.ndarray
    y: np.ndarray
    S: np.ndarray

    def predict(
        self,
        q_ref: np.ndarray,
        gyro_frd_radps: np.ndarray,
        accel_frd_mps2: np.ndarray,
        dt_s: float,
        noise: ProcessNoise,
    ) -> np.ndarray: ...

    def fuse(
        self,
        kind: int,
        z: np.ndarray,
        r_diag: np.ndarray,
        gate_sd: float,
        q_ref: np.ndarray,
        args: np.ndarray,
    ) -> tuple[bool, float, np.ndarray]: ...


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
        self._hx = _BATCH_HX
        if form == "srukf":
            self._filter = SquareRootUkf(STATE_DIM, merwe_points(), propagate_sigmas)
        elif form == "ekf":
            self._filter = ExtendedKf(STATE_DIM, propagate_sigmas)
        elif reference:
            self._filter = UnscentedKalmanFilter(
                STATE_DIM,
                meas.MOCAP_DIM,
                0.01,
                row_wise(meas.mocap_h, False),
                row_wise(propagate_sigmas, True),
                merwe_points(),
            )
            self._hx = tuple(row_wise(fn, False) for fn in _BATCH_HX)
        else:
            self._filter = BatchUkf(
                STATE_DIM,
                meas.MOCAP_DIM,
                0.01,
                meas.mocap_h,
                propagate_sigmas,
                merwe_points(FastMerweSigmaPoints),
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
    return NumpyCore(form, reference)
