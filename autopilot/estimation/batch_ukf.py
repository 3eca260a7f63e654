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
from filterpy.kalman import UnscentedKalmanFilter, unscented_transform

BatchFn = Callable[..., np.ndarray]


class BatchUkf(UnscentedKalmanFilter):
    """UnscentedKalmanFilter whose fx(sigmas, dt, **kw) and hx(sigmas, **kw) take (N, dim_x)
    arrays and return (N, dim_x) / (N, dim_z). Only the default (subtractive) residuals and means
    are supported: the filter state is a vector space (attitude is an error rotation vector)."""

    def compute_process_sigmas(self, dt: float, fx: BatchFn | None = None, **fx_args: Any) -> None:
        fx = self.fx if fx is None else fx
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = fx(sigmas, dt, **fx_args)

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


def row_wise(batch_fn: BatchFn, takes_dt: bool) -> Callable[..., np.ndarray]:
    """Per-sigma-point callable (filterpy's fx(x, dt, **kw) or hx(x, **kw)) from a batch one."""
    if takes_dt:

        def fx(x: np.ndarray, dt: float, **kw: Any) -> np.ndarray:
            return batch_fn(x[None, :], dt, **kw)[0]

        return fx

    def hx(x: np.ndarray, **kw: Any) -> np.ndarray:
        return batch_fn(x[None, :], **kw)[0]

    return hx
