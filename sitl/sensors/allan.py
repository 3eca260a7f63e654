"""Allan variance of sensor recordings, and the white-noise / random-walk fit Kalibr uses.

For white noise of density N plus a bias random walk of coefficient K the Allan variance is
    AVAR(tau) = N^2 / tau + K^2 * tau / 3,
linear in (N^2, K^2), so both come from one weighted least-squares fit over many taus.
"""

from __future__ import annotations

import numpy as np


def overlapping_allan_variance(samples: np.ndarray, dt_s: float, m: np.ndarray) -> np.ndarray:
    """Overlapping Allan variance of a rate signal (not integrated), shape (len(m),) per column.

    samples: shape (n,) or (n, k) — k independent channels (axes) give shape (len(m), k).
    m: cluster sizes in samples (tau = m * dt_s), each < n / 2.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    n = x.shape[0]
    m = np.asarray(m, dtype=int)
    if np.any(m < 1) or np.any(2 * m >= n):
        raise ValueError(f"cluster sizes must be in [1, n/2) for n = {n}")
    if dt_s <= 0.0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    # theta: the integrated signal (angle for a gyro), so cluster averages are differences.
    theta = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)]) * dt_s
    out = np.empty((m.size, x.shape[1]))
    for i, mi in enumerate(m):
        tau = mi * dt_s
        d = theta[2 * mi :] - 2.0 * theta[mi:-mi] + theta[: -2 * mi]
        out[i] = np.mean(d * d, axis=0) / (2.0 * tau * tau)
    return out if np.asarray(samples).ndim > 1 else out[:, 0]


def fit_white_and_random_walk(
    tau_s: np.ndarray, avar: np.ndarray, iterations: int = 4
) -> tuple[float, float]:
    """(noise density N, random-walk coefficient K) fitting AVAR = N^2/tau + K^2 tau/3.

    Weighted least squares with each point's expected standard error as its scale: an Allan
    variance estimated at tau from a record of length T has about T / tau degrees of freedom, so
    its standard error is about model(tau) * sqrt(tau / T). Weighting by the measured value
    instead would favour the points that happen to read low and bias K down; not down-weighting
    long taus lets their few degrees of freedom dominate K. The model in the weights is refined by
    iterating."""
    tau = np.asarray(tau_s, dtype=float)
    y = np.asarray(avar, dtype=float)
    if tau.shape != y.shape or tau.ndim != 1 or tau.size < 2 or np.any(y <= 0.0):
        raise ValueError("tau_s and avar must be 1-D, the same length (>= 2), avar > 0")
    if np.any(tau <= 0.0):
        raise ValueError("tau_s must be > 0")
    basis = np.column_stack([1.0 / tau, tau / 3.0])
    model = y
    coef = np.zeros(2)
    for _ in range(iterations):
        weight = 1.0 / (model * np.sqrt(tau))
        coef, *_ = np.linalg.lstsq(basis * weight[:, None], y * weight, rcond=None)
        coef = np.maximum(coef, 0.0)
        refined = basis @ coef
        if not np.all(refined > 0.0):
            break
        model = refined
    n2, k2 = coef
    return float(np.sqrt(n2)), float(np.sqrt(k2))
