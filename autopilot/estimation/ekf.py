"""Extended Kalman filter baseline on the navigation filter's own batch process and measurement
functions (the paper's alternative to the UKF).

The Jacobians are central differences of those same functions, evaluated for all perturbed states
in one batch call, so the EKF and the UKFs differ only in how they carry the covariance through
the nonlinearity — which is the comparison the paper's choice of the UKF rests on. The
covariance update is the Joseph form (P stays symmetric positive semi-definite up to rounding).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

BatchFn = Callable[..., np.ndarray]

# Central-difference step per state: far below the states' 1-sigma (mm, mrad, mrad/s) so the
# Jacobian is the local one, far above rounding of values of order 1-10 (error ~ 1e-16 / step).
JACOBIAN_STEP = 1e-6


def jacobian(
    fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(fn(x) (m,), d fn / d x (m, n)) by central differences of a batch fn (N, n) -> (N, m)."""
    n = x.shape[0]
    step = JACOBIAN_STEP * np.eye(n)
    points = np.concatenate((x[None, :], x + step, x - step))
    out = np.atleast_2d(fn(points))
    return out[0], (out[1 : n + 1] - out[n + 1 :]).T / (2.0 * JACOBIAN_STEP)


class ExtendedKf:
    """EKF with the interface of the navigation filter's unscented cores: x (dim_x,), P, Q,
    y and S of the last update; fx(states (N, dim_x), dt, **kw), hx(states, **kw) batch fns."""

    def __init__(self, dim_x: int, fx: BatchFn) -> None:
        self.dim_x = dim_x
        self.fx = fx
        self.x = np.zeros(dim_x)
        self.P = np.eye(dim_x)
        self.Q = np.eye(dim_x)
        self.y = np.zeros(0)
        self.S = np.zeros((0, 0))

    def save(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x.copy(), self.P.copy()

    def restore(self, saved: tuple[np.ndarray, np.ndarray]) -> None:
        self.x, self.P = saved[0].copy(), saved[1].copy()

    def predict(self, dt: float, **fx_args: Any) -> None:
        x_next, f = jacobian(lambda s: self.fx(s, dt, **fx_args), self.x)
        self.x = x_next
        self.P = f @ self.P @ f.T + self.Q

    def update(self, z: np.ndarray, R: np.ndarray, hx: BatchFn, **hx_args: Any) -> None:
        zp, h = jacobian(lambda s: hx(s, **hx_args), self.x)
        ph_t = self.P @ h.T
        s = h @ ph_t + R
        k = np.linalg.solve(s, ph_t.T).T
        self.y = np.asarray(z, dtype=float) - zp
        self.S = s
        i_kh = np.eye(self.dim_x) - k @ h
        self.x = self.x + k @ self.y
        self.P = i_kh @ self.P @ i_kh.T + k @ R @ k.T
