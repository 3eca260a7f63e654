"""filterpy's UnscentedKalmanFilter with the process and measurement functions applied to all
sigma points at once, and a row-wise adapter for the unmodified filterpy reference.

filterpy calls fx and hx once per sigma point in a Python loop; for 31 sigma points of a 15-state
filter those calls dominate the cost. BatchUkf keeps filterpy's sigma points, weights, unscented
transform and gain algebra and only replaces the two loops by one call on an (N, dim) array.
`row_wise` turns the same batch functions into the per-point callables the unmodified filterpy
filter expects, so the two can be checked against each other on the same inputs.
"""

from __future__ import annotations

from collections.abc import Callable
from copy import deepcopy
from typing import Any

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter, unscented_transform

BatchFn = Callable[..., np.ndarray]


class BatchUkf(UnscentedKalmanFilter):
    """UnscentedKalmanFilter whose fx(sigmas, dt, **kw) and hx(sigmas, **kw) take (N, dim_x)
    arrays and return (N, dim_x) / (N, dim_z). Only the default (subtractive) residuals and means
    are supported: the filter state is a vector space (attitude is an error rotation vector)."""

    def predict(
        self, dt: float | None = None, UT: Any = None, fx: BatchFn | None = None, **fx_args: Any
    ) -> None:
        # filterpy's predict, minus its final redraw of sigma points from the predicted (x, P):
        # the navigation filter changes x (attitude reset) before any update and redraws then.
        dt = self._dt if dt is None else dt
        sigmas_f = self._propagate_sigmas(dt, fx, **fx_args)
        self.x, self.P = unscented_transform(sigmas_f, self.Wm, self.Wc, self.Q)
        self.x_prior = self.x.copy()
        self.P_prior = self.P.copy()

    def compute_process_sigmas(self, dt: float, fx: BatchFn | None = None, **fx_args: Any) -> None:
        self._propagate_sigmas(dt, fx, **fx_args)

    def _propagate_sigmas(self, dt: float, fx: BatchFn | None, **fx_args: Any) -> np.ndarray:
        fx = self.fx if fx is None else fx
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        sigmas_f: np.ndarray = fx(sigmas, dt, **fx_args)
        self.sigmas_f = sigmas_f
        return sigmas_f

    def update(
        self,
        z: np.ndarray,
        R: np.ndarray | None = None,
        UT: Any = None,
        hx: BatchFn | None = None,
        **hx_args: Any,
    ) -> None:
        # Same algebra as filterpy 2.0.0 UnscentedKalmanFilter.update, with batch hx and a matrix
        # product for the cross covariance.
        hx = self.hx if hx is None else hx
        R = self.R if R is None else R
        self.sigmas_h = np.atleast_2d(hx(self.sigmas_f, **hx_args))
        zp, self.S = unscented_transform(self.sigmas_h, self.Wm, self.Wc, R)
        self.SI = self.inv(self.S)
        dx = self.sigmas_f - self.x
        dz = self.sigmas_h - zp
        pxz = (dx * self.Wc[:, None]).T @ dz
        self.K = pxz @ self.SI
        self.y = z - zp
        self.x = self.x + self.K @ self.y
        self.P = self.P - self.K @ self.S @ self.K.T
        self.z = deepcopy(z)
        self.x_post = self.x.copy()
        self.P_post = self.P.copy()
        self._log_likelihood = None
        self._likelihood = None
        self._mahalanobis = None


class FastMerweSigmaPoints(MerweScaledSigmaPoints):
    """MerweScaledSigmaPoints with the sigma points built by array operations instead of a loop
    over the state dimension; the same points (same Cholesky factor, same order)."""

    def sigma_points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        n = self.n
        x = np.asarray(x, dtype=float)
        if x.shape != (n,):
            raise ValueError(f"expected x of shape ({n},), got {x.shape}")
        lambda_ = self.alpha**2 * (n + self.kappa) - n
        u = self.sqrt((lambda_ + n) * np.atleast_2d(P))
        sigmas = np.empty((2 * n + 1, n))
        sigmas[0] = x
        sigmas[1 : n + 1] = x + u
        sigmas[n + 1 :] = x - u
        return sigmas


def row_wise(batch_fn: BatchFn, takes_dt: bool) -> Callable[..., np.ndarray]:
    """Per-sigma-point callable (filterpy's fx(x, dt, **kw) or hx(x, **kw)) from a batch one."""
    if takes_dt:

        def fx(x: np.ndarray, dt: float, **kw: Any) -> np.ndarray:
            return batch_fn(x[None, :], dt, **kw)[0]

        return fx

    def hx(x: np.ndarray, **kw: Any) -> np.ndarray:
        return batch_fn(x[None, :], **kw)[0]

    return hx
