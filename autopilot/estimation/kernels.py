"""The navigation filter's steps compiled with numba: one call per predict, one per update.

Each kernel is the whole step of one core — reference attitude propagation, sigma points (or the
EKF's Jacobian points), the process or measurement model of every point, the unscented transform
(or the linearised propagation), the gate, and the USQUE attitude fold — so that a step costs one
Python call. They compute what the numpy forms compute (autopilot.estimation.process_model,
measurements, batch_ukf, sqrt_ukf, ekf; same formulas, same order of points), agreeing with them
to rounding; tests/unit/test_estimation_compiled.py holds them together. This module imports numba:
import it through autopilot.estimation.compiled, which falls back to the numpy forms without it.

Conventions: x (15,) and the covariance p (15, 15) (its upper factor u for the square-root core)
are updated in place; q_ref (4,) is read and the new reference is returned. A kernel returns
NOT_PD (and changes nothing) when a Cholesky pivot is not positive. Measurement kinds and their
args are autopilot.estimation.cores' (MOCAP, MAG, SONAR); r_diag holds the measurement variances
(independent axes).
Each form's two kernels are compiled by `load(form)` for one explicit signature and cached on
disk (cache=True, the helpers compiled into them): the first load after an edit of this file
compiles (tens of seconds), every later one loads (`make setup` and `make test` compile all
three forms first: python -m autopilot.estimation).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numba import njit

from autopilot.estimation.cores import MAG, MEASUREMENT_DIM, MOCAP
from autopilot.estimation.ekf import JACOBIAN_STEP
from autopilot.estimation.process_model import STATE_DIM
from flightcore.constants import STANDARD_GRAVITY_MPS2

OK, NOT_PD = 0, 1

# Below this (rad) exp / log of a rotation use their series (flightcore.rotation's thresholds).
_EXP_SERIES_RAD = 1e-4
_LOG_SERIES_RAD = 1e-6
# A sonar sigma point this tilted or more sees the floor at this cosine (measurements.sonar_h).
_MIN_COS_TILT = 1e-3

_N = STATE_DIM
_F8_1D = "float64[::1]"
_F8_2D = "float64[:, ::1]"
_PREDICT = f"int64({_F8_1D}, {_F8_2D}, {_F8_1D}, {_F8_1D}, {_F8_1D}, float64, {_F8_2D}, {_F8_1D}, {_F8_1D}, float64, {_F8_1D})"  # noqa: E501
_FUSE = f"float64(int64, {_F8_1D}, {_F8_2D}, {_F8_1D}, {_F8_1D}, {_F8_1D}, float64, {_F8_1D}, {_F8_1D}, {_F8_1D}, float64, {_F8_1D}, {_F8_2D}, {_F8_1D})"  # noqa: E501


# -- rotations on scalars (flightcore.rotation's conventions: [w, x, y, z], Hamilton) -------------


@njit
def _qmul(a, b):
    return (
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


@njit
def _qexp(x, y, z):
    """Unit quaternion of the rotation vector (x, y, z) rad."""
    angle = math.sqrt(x * x + y * y + z * z)
    k = 0.5 - angle * angle / 48.0 if angle < _EXP_SERIES_RAD else math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), x * k, y * k, z * k)


@njit
def _qlog(q):
    """Rotation vector (rad, angle in [0, pi]) of a unit quaternion."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half < _LOG_SERIES_RAD:
        scale = 2.0 / max(w, 1e-12)
    else:
        scale = 2.0 * math.atan2(sin_half, w) / sin_half
    return (x * scale, y * scale, z * scale)


@njit
def _qnormalize(q):
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0.0:
        norm = -norm
    return (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)


@njit
def _rotmat(q):
    """R_ned_frd of q_ned_frd as nine scalars, row major."""
    w, x, y, z = q
    return (
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )


@njit
def _tuple4(a):
    return (a[0], a[1], a[2], a[3])


@njit
def _wrap_pi(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# -- the models, for every point -------------------------------------------------------------------


@njit
def _reference_next(q_ref, gyro, x, dt):
    """process_model.propagate_reference: q_ref turned by the bias-corrected gyro over dt."""
    e = _qexp((gyro[0] - x[9]) * dt, (gyro[1] - x[10]) * dt, (gyro[2] - x[11]) * dt)
    return _qnormalize(_qmul(_tuple4(q_ref), e))


@njit
def _propagate(points, dt, q_ref, q_ref_next, gyro, accel):
    """process_model.propagate_sigmas for every row of points (rows, 15)."""
    out = np.empty_like(points)
    conj_next = (q_ref_next[0], -q_ref_next[1], -q_ref_next[2], -q_ref_next[3])
    for i in range(points.shape[0]):
        s = points[i]
        q = _qmul(q_ref, _qexp(s[6], s[7], s[8]))
        r = _rotmat(q)
        fx, fy, fz = accel[0] - s[12], accel[1] - s[13], accel[2] - s[14]
        an = r[0] * fx + r[1] * fy + r[2] * fz
        ae = r[3] * fx + r[4] * fy + r[5] * fz
        ad = r[6] * fx + r[7] * fy + r[8] * fz + STANDARD_GRAVITY_MPS2
        turn = _qexp((gyro[0] - s[9]) * dt, (gyro[1] - s[10]) * dt, (gyro[2] - s[11]) * dt)
        q_next = _qmul(q, turn)
        att = _qlog(_qmul(conj_next, q_next))
        half_dt2 = 0.5 * dt**2
        out[i, 0] = s[0] + s[3] * dt + an * half_dt2
        out[i, 1] = s[1] + s[4] * dt + ae * half_dt2
        out[i, 2] = s[2] + s[5] * dt + ad * half_dt2
        out[i, 3] = s[3] + an * dt
        out[i, 4] = s[4] + ae * dt
        out[i, 5] = s[5] + ad * dt
        out[i, 6], out[i, 7], out[i, 8] = att
        for j in range(9, _N):
            out[i, j] = s[j]
    return out


@njit
def _measure(kind, points, q_ref, args):
    """measurements.mocap_h / mag_h / sonar_h for every row of points: (rows, m)."""
    rows = points.shape[0]
    out = np.empty((rows, MEASUREMENT_DIM[kind]))
    for i in range(rows):
        s = points[i]
        q = _qmul(q_ref, _qexp(s[6], s[7], s[8]))
        if kind == MOCAP:
            latency = args[1]
            for j in range(3):
                out[i, j] = s[j] - s[3 + j] * latency
            back = _qexp(
                -(args[2] - s[9]) * latency,
                -(args[3] - s[10]) * latency,
                -(args[4] - s[11]) * latency,
            )
            w, x, y, z = _qmul(q, back)
            yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            out[i, 3] = _wrap_pi(yaw - args[0])
        elif kind == MAG:
            r = _rotmat(q)
            for j in range(3):
                out[i, j] = r[j] * args[0] + r[3 + j] * args[1] + r[6 + j] * args[2]
        else:
            cos_tilt = _rotmat(q)[8]
            out[i, 0] = max(-s[2], 0.0) / max(cos_tilt, _MIN_COS_TILT)
    return out


# -- linear algebra on small matrices --------------------------------------------------------------


@njit
def _cholesky_lower(a):
    """Lower L with L L^T = a, and whether every pivot was positive."""
    n = a.shape[0]
    low = np.zeros_like(a)
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 0.0:
            return low, False
        ljj = math.sqrt(d)
        low[j, j] = ljj
        for i in range(j + 1, n):
            v = a[i, j]
            for k in range(j):
                v -= low[i, k] * low[j, k]
            low[i, j] = v / ljj
    return low, True


@njit
def _solve_spd(s, b):
    """s^-1 b for a small SPD s (m, m) and b (m, k), by Cholesky; ok False when s is not PD."""
    low, ok = _cholesky_lower(s)
    m, k = b.shape
    out = b.copy()
    if not ok:
        return out, False
    for c in range(k):
        for i in range(m):
            v = out[i, c]
            for j in range(i):
                v -= low[i, j] * out[j, c]
            out[i, c] = v / low[i, i]
        for i in range(m - 1, -1, -1):
            v = out[i, c]
            for j in range(i + 1, m):
                v -= low[j, i] * out[j, c]
            out[i, c] = v / low[i, i]
    return out, True


@njit
def _qr_r(a):
    """sqrt_ukf._qr_r: the R of a Householder QR of a (rows >= columns), diagonal >= 0."""
    a = a.copy()
    m, n = a.shape
    for j in range(n):
        norm2 = 0.0
        for i in range(j, m):
            norm2 += a[i, j] * a[i, j]
        if norm2 == 0.0:
            continue
        alpha = -math.sqrt(norm2) if a[j, j] > 0.0 else math.sqrt(norm2)
        v0 = a[j, j] - alpha
        vnorm2 = norm2 - a[j, j] * a[j, j] + v0 * v0
        if vnorm2 == 0.0:
            continue
        for k in range(j + 1, n):
            dot = v0 * a[j, k]
            for i in range(j + 1, m):
                dot += a[i, j] * a[i, k]
            f = 2.0 * dot / vnorm2
            a[j, k] -= f * v0
            for i in range(j + 1, m):
                a[i, k] -= f * a[i, j]
        a[j, j] = alpha
    r = np.zeros((n, n))
    for i in range(n):
        sign = -1.0 if a[i, i] < 0.0 else 1.0
        for k in range(i, n):
            r[i, k] = sign * a[i, k]
    return r


# -- pieces every core shares ----------------------------------------------------------------------


@njit
def _sigma_points(x, columns, spread):
    """x, then x + spread * each column of `columns`, then x - each (filterpy's order)."""
    n = x.shape[0]
    out = np.empty((2 * n + 1, n))
    out[0] = x
    for k in range(n):
        for j in range(n):
            d = spread * columns[j, k]
            out[1 + k, j] = x[j] + d
            out[1 + n + k, j] = x[j] - d
    return out


@njit
def _weighted_mean(wm, points):
    out = np.zeros(points.shape[1])
    for i in range(points.shape[0]):
        for j in range(points.shape[1]):
            out[j] += wm[i] * points[i, j]
    return out


@njit
def _deviations(points, mean):
    out = np.empty_like(points)
    for i in range(points.shape[0]):
        for j in range(points.shape[1]):
            out[i, j] = points[i, j] - mean[j]
    return out


@njit
def _weighted_cross(wc, a, b):
    """sum_i wc_i a_i b_i^T for rows a (N, p), b (N, q): (p, q)."""
    p, q = a.shape[1], b.shape[1]
    out = np.zeros((p, q))
    for i in range(a.shape[0]):
        w = wc[i]
        for r in range(p):
            war = w * a[i, r]
            for c in range(q):
                out[r, c] += war * b[i, c]
    return out


@njit
def _weighted_gram(wc, a):
    """sum_i wc_i a_i a_i^T (p, p), symmetric: the upper triangle summed, then mirrored."""
    p = a.shape[1]
    out = np.zeros((p, p))
    for i in range(a.shape[0]):
        w = wc[i]
        for r in range(p):
            war = w * a[i, r]
            for c in range(r, p):
                out[r, c] += war * a[i, c]
    for r in range(p):
        for c in range(r):
            out[r, c] = out[c, r]
    return out


@njit
def _gate_ratio(y, s, gate_sd):
    """Largest y_i^2 / (gate^2 S_ii); NaN when any is (never fused)."""
    ratio = 0.0
    for i in range(y.shape[0]):
        v = y[i] * y[i] / (gate_sd * gate_sd * s[i, i])
        if not v <= ratio:
            ratio = v  # NaN, once met, is kept: NaN <= anything is False
    return ratio


@njit
def _fold(x, p, q_ref, symmetrise):
    """The USQUE reset: the mean attitude error into q_ref, zeroed in x; P symmetrised."""
    q = _qnormalize(_qmul(q_ref, _qexp(x[6], x[7], x[8])))
    x[6] = x[7] = x[8] = 0.0
    if symmetrise:
        n = p.shape[0]
        for i in range(n):
            for j in range(i + 1, n):
                v = 0.5 * (p[i, j] + p[j, i])
                p[i, j] = v
                p[j, i] = v
    return np.array(q)


@njit
def _innovation_moments(kind, points, x, z, r_diag, q_ref, args, wm, wc, y_out, s_out):
    """Measurement sigma points' mean, deviations, S (into s_out), P_xz; y into y_out."""
    zs = _measure(kind, points, q_ref, args)
    zp = _weighted_mean(wm, zs)
    dz = _deviations(zs, zp)
    dx = _deviations(points, x)
    s = _weighted_gram(wc, dz)
    m = zp.shape[0]
    for i in range(m):
        s[i, i] += r_diag[i]
        y_out[i] = z[i] - zp[i]
    s_out[:, :] = s
    return dx, dz, _weighted_cross(wc, dx, dz)


@njit
def _gated_gain(kind, points, x, z, r_diag, gate_sd, q_ref, args, wm, wc, y_out, s_out):
    """The unscented update up to its gain: y and S (into y_out, s_out), the gate ratio, the
    deviations dx, dz, P_xz and K^T = S^-1 P_xz^T; the ratio is NaN when S is not PD (K^T empty
    unless the ratio is <= 1)."""
    dx, dz, pxz = _innovation_moments(kind, points, x, z, r_diag, q_ref, args, wm, wc, y_out, s_out)
    ratio = _gate_ratio(y_out, s_out, gate_sd)
    if not ratio <= 1.0:
        return ratio, dx, dz, pxz, np.zeros((0, 0))
    k_t, ok = _solve_spd(s_out, pxz.T.copy())
    return (ratio if ok else math.nan), dx, dz, pxz, k_t


# -- the three cores -------------------------------------------------------------------------------


@njit(cache=True)
def ukf_predict(x, p, q_ref, gyro, accel, dt, q_noise, wm, wc, spread, q_ref_out):
    """Unscented predict over dt of x, p (in place); the folded reference into q_ref_out."""
    low, ok = _cholesky_lower(p)
    if not ok:
        return NOT_PD
    q_next = _reference_next(q_ref, gyro, x, dt)
    sf = _propagate(_sigma_points(x, low, spread), dt, _tuple4(q_ref), q_next, gyro, accel)
    mean = _weighted_mean(wm, sf)
    dev = _deviations(sf, mean)
    x[:] = mean
    p[:, :] = _weighted_gram(wc, dev) + q_noise
    q_ref_out[:] = _fold(x, p, q_next, True)
    return OK


@njit(cache=True)
def ukf_fuse(kind, x, p, q_ref, z, r_diag, gate_sd, args, wm, wc, spread, y_out, s_out, q_ref_out):
    """One gated unscented update of x, p (in place when fused); returns the gate ratio (fused
    when <= 1, NaN when P is not positive definite)."""
    low, ok = _cholesky_lower(p)
    if not ok:
        return math.nan
    q = _tuple4(q_ref)
    ratio, _dx, _dz, pxz, k_t = _gated_gain(
        kind, _sigma_points(x, low, spread), x, z, r_diag, gate_sd, q, args, wm, wc, y_out, s_out
    )
    if not ratio <= 1.0:
        return ratio
    # x += K y; P -= K S K^T = P_xz K^T.
    n, m = x.shape[0], y_out.shape[0]
    for i in range(n):
        for c in range(m):
            x[i] += k_t[c, i] * y_out[c]
    for i in range(n):
        for j in range(n):
            v = 0.0
            for c in range(m):
                v += pxz[i, c] * k_t[c, j]
            p[i, j] -= v
    q_ref_out[:] = _fold(x, p, q, True)
    return ratio


@njit(cache=True)
def srukf_predict(x, u, q_ref, gyro, accel, dt, q_upper, wm, wc, spread, q_ref_out):
    """Square-root predict: u (upper, P = u^T u) from one QR of the weighted deviations stacked
    on q_upper (the upper factor of Q)."""
    n = x.shape[0]
    q_next = _reference_next(q_ref, gyro, x, dt)
    sf = _propagate(_sigma_points(x, u.T, spread), dt, _tuple4(q_ref), q_next, gyro, accel)
    mean = _weighted_mean(wm, sf)
    dev = _deviations(sf, mean)
    rows = sf.shape[0]
    stacked = np.empty((rows + n, n))
    for i in range(rows):
        w = math.sqrt(wc[i])
        for j in range(n):
            stacked[i, j] = w * dev[i, j]
    stacked[rows:] = q_upper
    x[:] = mean
    u[:, :] = _qr_r(stacked)
    q_ref_out[:] = _fold(x, u, q_next, False)
    return OK


@njit(cache=True)
def srukf_fuse(
    kind, x, u, q_ref, z, r_diag, gate_sd, args, wm, wc, spread, y_out, s_out, q_ref_out
):
    """Square-root update: the posterior factor from one QR of [sqrt(Wc)(dx - K dz); sqrt(R) K^T]
    (sqrt_ukf's square-root Joseph form)."""
    q = _tuple4(q_ref)
    points = _sigma_points(x, u.T, spread)
    ratio, dx, dz, _pxz, k_t = _gated_gain(
        kind, points, x, z, r_diag, gate_sd, q, args, wm, wc, y_out, s_out
    )
    if not ratio <= 1.0:
        return ratio
    rows, n, m = points.shape[0], x.shape[0], y_out.shape[0]
    stacked = np.empty((rows + m, n))
    for i in range(rows):
        w = math.sqrt(wc[i])
        for j in range(n):
            v = dx[i, j]
            for c in range(m):
                v -= dz[i, c] * k_t[c, j]
            stacked[i, j] = w * v
    for c in range(m):
        root = math.sqrt(r_diag[c])
        for j in range(n):
            stacked[rows + c, j] = root * k_t[c, j]
    for i in range(n):
        for c in range(m):
            x[i] += k_t[c, i] * y_out[c]
    u[:, :] = _qr_r(stacked)
    q_ref_out[:] = _fold(x, u, q, False)
    return ratio


@njit
def _jacobian_points(x):
    """ekf.jacobian's points: x, then x + step e_k, then x - step e_k."""
    return _sigma_points(x, np.eye(x.shape[0]), JACOBIAN_STEP)


@njit
def _central_difference(out, n):
    """d f / d x (m, n) from f at _jacobian_points (rows 1..n plus, n+1..2n minus)."""
    m = out.shape[1]
    jac = np.empty((m, n))
    for k in range(n):
        for r in range(m):
            jac[r, k] = (out[1 + k, r] - out[1 + n + k, r]) / (2.0 * JACOBIAN_STEP)
    return jac


@njit(cache=True)
def ekf_predict(x, p, q_ref, gyro, accel, dt, q_noise, wm, wc, spread, q_ref_out):
    """EKF predict: x through the model, P = F P F^T + Q with F by central differences."""
    n = x.shape[0]
    q_next = _reference_next(q_ref, gyro, x, dt)
    out = _propagate(_jacobian_points(x), dt, _tuple4(q_ref), q_next, gyro, accel)
    f = _central_difference(out, n)
    x[:] = out[0]
    p[:, :] = f @ p @ f.T + q_noise
    q_ref_out[:] = _fold(x, p, q_next, True)
    return OK


@njit(cache=True)
def ekf_fuse(kind, x, p, q_ref, z, r_diag, gate_sd, args, wm, wc, spread, y_out, s_out, q_ref_out):
    """EKF update with the Joseph form (ekf.ExtendedKf.update)."""
    n = x.shape[0]
    q = _tuple4(q_ref)
    out = _measure(kind, _jacobian_points(x), q, args)
    h = _central_difference(out, n)
    m = h.shape[0]
    ph_t = p @ h.T
    s = h @ ph_t
    for i in range(m):
        s[i, i] += r_diag[i]
        y_out[i] = z[i] - out[0, i]
    s_out[:, :] = s
    ratio = _gate_ratio(y_out, s_out, gate_sd)
    if not ratio <= 1.0:
        return ratio
    k_t, ok = _solve_spd(s, ph_t.T.copy())
    if not ok:
        return math.nan
    k = k_t.T.copy()
    i_kh = np.eye(n) - k @ h
    k_r = k.copy()
    for c in range(m):
        k_r[:, c] *= r_diag[c]
    for i in range(n):
        for c in range(m):
            x[i] += k[i, c] * y_out[c]
    p[:, :] = i_kh @ p @ i_kh.T + k_r @ k.T
    q_ref_out[:] = _fold(x, p, q, True)
    return ratio


_KERNELS: dict[str, tuple[Any, Any]] = {
    "ukf": (ukf_predict, ukf_fuse),
    "srukf": (srukf_predict, srukf_fuse),
    "ekf": (ekf_predict, ekf_fuse),
}


@functools.cache
def load(form: str) -> tuple[Any, Any]:
    """The predict and fuse kernels of form ("ukf", "srukf", "ekf"), compiled for their one
    signature — loaded from the cache when it is fresh — and closed to any other (a call with
    other types raises TypeError instead of compiling in flight). Only the form that runs is
    loaded: each pair costs memory and load time."""
    pair = _KERNELS[form]
    for kernel, signature in zip(pair, (_PREDICT, _FUSE), strict=True):
        kernel.compile(signature)
        kernel.disable_compile()
    return pair
