"""The filter cores NavigationFilter runs, behind one interface: the numpy forms (filterpy's
reference, the batch UKF, the square-root UKF, the EKF: autopilot.estimation.numpy_core) and
their compiled twins (autopilot.estimation.compiled), chosen by navigation_filter.make_core.
Each is imported only when made, so a compiled autopilot never imports filterpy (nor its scipy
and matplotlib).

A core carries x (15,) and P (15, 15) and does the two steps of the navigation filter with the
reference attitude q_ref carried beside it (process_model's USQUE layout):

    q_ref = core.predict(q_ref, gyro_frd_radps, accel_frd_mps2, dt_s, noise)
    fused, ratio, q_ref = core.fuse(kind, z, r_diag, gate_sd, q_ref, args)

Each step ends with the attitude fold (the mean δθ moved into q_ref, P symmetrised). fuse gates
(ratio = max y_i^2 / (gate^2 S_ii); fused when <= 1) and leaves x and P as they were when it
does not fuse; y and S of its last call are kept either way (kind and args: MOCAP, MAG, SONAR
below). Every core's state is the same (x, P), so a
running filter can change its core at any instant without losing its estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

# The filter cores NavigationFilter can run; EKF_FORM is the index into this tuple.
FILTER_FORMS = ("ukf", "srukf", "ekf")
# Measurement kinds, their names and dimensions. args of fuse by kind: MOCAP yaw_meas_rad,
# latency_s, gyro_frd_radps[3] (z = north, east, down, 0); MAG mag_ref_ned_gauss[3]; SONAR none.
MOCAP, MAG, SONAR = 0, 1, 2
KIND_NAMES = ("mocap", "mag", "sonar")
MEASUREMENT_DIM = (4, 3, 1)


# The Van der Merwe scaled sigma points of every unscented core: with these every weight is
# non-negative (see navigation_filter).
MERWE_ALPHA, MERWE_BETA, MERWE_KAPPA = 1.0, 2.0, 0.0


@dataclass(frozen=True)
class SigmaWeights:
    """Van der Merwe's weights of the 2n + 1 points (filterpy's MerweScaledSigmaPoints Wm, Wc)
    and the spread: the points are x and x +- spread * each column of chol(P)."""

    wm: np.ndarray
    wc: np.ndarray
    spread: float


def merwe_weights(
    n: int, alpha: float = MERWE_ALPHA, beta: float = MERWE_BETA, kappa: float = MERWE_KAPPA
) -> SigmaWeights:
    """Van der Merwe & Wan's scaled weights (a test holds them to filterpy's)."""
    lambda_ = alpha**2 * (n + kappa) - n
    wm = np.full(2 * n + 1, 0.5 / (n + lambda_))
    wc = wm.copy()
    wm[0] = lambda_ / (n + lambda_)
    wc[0] = wm[0] + (1.0 - alpha**2 + beta)
    return SigmaWeights(wm, wc, math.sqrt(n + lambda_))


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

    @property
    def y(self) -> np.ndarray: ...  # the last fuse's innovation (m,)
    @property
    def S(self) -> np.ndarray: ...  # and its covariance (m, m)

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
