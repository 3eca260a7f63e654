"""Square-root unscented Kalman filter (van der Merwe & Wan, ICASSP 2001) on batch functions.

The filter carries an upper-triangular factor U of the covariance (P = U^T U, the factor
filterpy's MerweScaledSigmaPoints takes from scipy's Cholesky) instead of P itself, so P can never
lose symmetry or positive semi-definiteness through rounding.

Predict: the factor of the predicted covariance is the R of a QR decomposition of the weighted
sigma deviations stacked on a square root of Q (van der Merwe & Wan, eq. 21).

Update: van der Merwe & Wan downdate the factor by the m columns of K·U_yy^T, which fails when
rounding makes the downdated matrix indefinite. This form instead takes the factor of the
posterior from one QR of the stacked rows sqrt(Wc_i)·(X_i - x - K (Z_i - z̄)) and U_R·K^T.
Their Gram matrix is Σ Wc (dx - K dz)(dx - K dz)^T + K R K^T = P - K P_yy K^T exactly when the
sigma points were drawn from (x, P) (Σ Wc dx dx^T = P, Σ Wc dx dz^T = P_xz): the same
posterior, as a sum of squares (the square-root Joseph form), so it needs no downdate at all.

The sigma points, weights and the order of the points are filterpy's (Van der Merwe scaled), and
the factor is kept with a positive diagonal — it is then the unique Cholesky factor, so this filter
agrees with filterpy's UnscentedKalmanFilter to rounding (tests/unit/test_estimation_forms.py).
Only weights with Wc >= 0 are supported (every alpha/beta/kappa whose centre weight Wc_0 is not
negative; the navigation filter uses alpha = 1, beta = 2, kappa = 0).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the navigation filter needs upper_sqrt without importing filterpy
    from filterpy.kalman import MerweScaledSigmaPoints

BatchFn = Callable[..., np.ndarray]


def upper_sqrt(m: np.ndarray) -> np.ndarray:
    """An upper-triangular U with U^T U = m for a symmetric positive semi-definite m (n, n).

    Cholesky when m is positive definite; otherwise (a zero process-noise term, say) the R of a
    QR of the eigen-decomposition square root, which is exact for semi-definite m."""
    try:
        return np.linalg.cholesky(m).T
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(0.5 * (m + m.T))
        if w.min() < -1e-9 * max(float(w.max()), 1e-300):
            raise ValueError("matrix is not positive semi-definite") from None
        root = np.sqrt(np.clip(w, 0.0, None))[:, None] * v.T
        return _qr_r(root)


def _qr_r(m: np.ndarray) -> np.ndarray:
    """The R factor of a QR decomposition of m (rows >= columns), diagonal made non-negative."""
    r: np.ndarray = np.linalg.qr(m, mode="r")  # type: ignore[assignment]
    return _positive_diagonal(r)


def _positive_diagonal(r: np.ndarray) -> np.ndarray:
    """R of a QR with its rows' signs flipped so the diagonal is non-negative (R^T R unchanged)."""
    signs = np.where(np.diag(r) < 0.0, -1.0, 1.0)
    return r * signs[:, None]


class SquareRootUkf:
    """Square-root UKF over a vector-space state of dim_x.

    fx(sigmas (N, dim_x), dt, **kw) -> (N, dim_x); hx(sigmas, **kw) -> (N, dim_z).
    Attributes as filterpy's UnscentedKalmanFilter where they mean the same: x (dim_x,), P
    (a property: U^T U; setting it refactors), Q (dim_x, dim_x), y (innovation), S (innovation
    covariance) of the last update; plus U, the upper-triangular factor of P.
    """

    def __init__(self, dim_x: int, points: MerweScaledSigmaPoints, fx: BatchFn) -> None:
        if points.n != dim_x:
            raise ValueError(f"sigma points are for {points.n} states, not {dim_x}")
        self.dim_x = dim_x
        self.fx = fx
        self.Wm = np.asarray(points.Wm, dtype=float)
        self.Wc = np.asarray(points.Wc, dtype=float)
        if self.Wc.min() < 0.0:
            raise ValueError("SquareRootUkf needs non-negative covariance weights (Wc_0 >= 0)")
        self._sqrt_wc = np.sqrt(self.Wc)[:, None]
        lambda_ = points.alpha**2 * (dim_x + points.kappa) - dim_x
        self._spread = float(np.sqrt(lambda_ + dim_x))
        self.x = np.zeros(dim_x)
        self.U = np.eye(dim_x)
        self.Q = np.eye(dim_x)
        self.y = np.zeros(0)
        self.S = np.zeros((0, 0))

    @property
    def P(self) -> np.ndarray:
        return self.U.T @ self.U

    @P.setter
    def P(self, value: np.ndarray) -> None:
        self.U = upper_sqrt(np.asarray(value, dtype=float))

    def sigma_points(self) -> np.ndarray:
        """(2 dim_x + 1, dim_x): x, then x + each row of spread·U, then x - each (filterpy's)."""
        u = self._spread * self.U
        return np.concatenate((self.x[None, :], self.x + u, self.x - u))

    def save(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x.copy(), self.U.copy()

    def restore(self, saved: tuple[np.ndarray, np.ndarray]) -> None:
        self.x, self.U = saved[0].copy(), saved[1].copy()

    def predict(self, dt: float, **fx_args: Any) -> None:
        sigmas_f = self.fx(self.sigma_points(), dt, **fx_args)
        x = self.Wm @ sigmas_f
        stacked = np.concatenate((self._sqrt_wc * (sigmas_f - x), upper_sqrt(self.Q)))
        self.x = x
        self.U = _qr_r(stacked)

    def update(self, z: np.ndarray, R: np.ndarray, hx: BatchFn, **hx_args: Any) -> None:
        sigmas = self.sigma_points()
        sigmas_h = np.atleast_2d(hx(sigmas, **hx_args))
        zp = self.Wm @ sigmas_h
        dz = sigmas_h - zp
        dx = sigmas - self.x
        r_root = upper_sqrt(R)
        u_zz = _qr_r(np.concatenate((self._sqrt_wc * dz, r_root)))
        pxz = (dx * self.Wc[:, None]).T @ dz
        self.S = u_zz.T @ u_zz
        # K = P_xz P_zz^-1 (m <= 4: a direct solve of the small system; scipy's triangular
        # solver costs milliseconds of call overhead here).
        k_t = np.linalg.solve(self.S, pxz.T)
        k = k_t.T
        self.y = np.asarray(z, dtype=float) - zp
        stacked = np.concatenate((self._sqrt_wc * (dx - dz @ k_t), r_root @ k_t))
        self.x = self.x + k @ self.y
        self.U = _qr_r(stacked)
