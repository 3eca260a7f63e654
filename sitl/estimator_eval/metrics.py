"""Accuracy and consistency figures of replayed filter runs (sitl.estimator_eval.replay).

Consistency (Bar-Shalom, Li & Kirubarajan, "Estimation with Applications to Tracking and
Navigation", ch. 5.4): over N independent Monte Carlo runs the average NEES at one instant,
ANEES = (1/N) Σ NEES_i, is chi-square with N·n degrees of freedom divided by N when the filter is
consistent (n = 15 states); likewise the average mocap NIS (n = 4). A filter passes at an instant
when the average lies inside the two-sided interval of that distribution; the test looks at
instants spaced apart (EVAL_SPACING_S) after the take-off transient, and asks that a share
(PASS_FRACTION) of them pass — at the 95 % level, 95 % of instants pass on average for a
consistent filter, so 80 % leaves room for the samples' correlation while a filter that is
over- or under-confident by a factor of two fails nearly every instant.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from autopilot.estimation.process_model import ACCEL_BIAS, ATT, GYRO_BIAS, POS, VEL
from sitl.estimator_eval.recording import FlightRecord
from sitl.estimator_eval.replay import MOCAP_DIM, STATE_DIM, FilterRun

CONFIDENCE = 0.95
PASS_FRACTION = 0.8
EVAL_SPACING_S = 0.25
# Bias convergence: the error stays below these for the rest of the run.
GYRO_BIAS_CONVERGED_RADPS = np.deg2rad(0.1)
ACCEL_BIAS_CONVERGED_MPS2 = 0.05


def chi2_interval(dof: int, n_runs: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Two-sided interval of the average of n_runs chi-square(dof) samples."""
    tail = 0.5 * (1.0 - confidence)
    total = dof * n_runs
    return float(chi2.ppf(tail, total) / n_runs), float(chi2.ppf(1.0 - tail, total) / n_runs)


@dataclass(frozen=True)
class Consistency:
    """ANEES / ANIS at the evaluation instants with their chi-square interval, and the verdict."""

    n_runs: int
    t_s: np.ndarray  # evaluation instants (sim time, s)
    anees: np.ndarray
    nees_bounds: tuple[float, float]
    anis: np.ndarray
    nis_bounds: tuple[float, float]

    @property
    def nees_inside(self) -> float:
        lo, hi = self.nees_bounds
        return float(np.mean((self.anees >= lo) & (self.anees <= hi)))

    @property
    def nis_inside(self) -> float:
        lo, hi = self.nis_bounds
        return float(np.mean((self.anis >= lo) & (self.anis <= hi)))

    @property
    def consistent(self) -> bool:
        return self.nees_inside >= PASS_FRACTION and self.nis_inside >= PASS_FRACTION


def consistency(record: FlightRecord, runs: Sequence[FilterRun], from_s: float) -> Consistency:
    """Consistency of runs (run i replayed on record's run i) from from_s to the end."""
    n = len(runs)
    if n < 2:
        raise ValueError("consistency needs at least two Monte Carlo runs")
    t_s = record.t_us * 1e-6
    step = max(round(EVAL_SPACING_S * 1e6 / float(record.t_us[1] - record.t_us[0])), 1)
    frames = np.flatnonzero(t_s >= from_s)[::step]
    nees = np.array([r.nees[frames] for r in runs])
    if not np.isfinite(nees).all():
        raise ValueError("a run is not aligned at every evaluation instant")
    # The NIS of each run's first gated mocap update at or after each evaluation frame.
    nis = np.full((n, frames.size), np.nan)
    for i, r in enumerate(runs):
        idx = np.searchsorted(r.mocap_nis_frame, frames)
        ok = idx < r.mocap_nis.size
        nis[i, ok] = r.mocap_nis[idx[ok]]
    return Consistency(
        n,
        t_s[frames],
        nees.mean(axis=0),
        chi2_interval(STATE_DIM, n),
        np.nanmean(nis, axis=0) if np.isfinite(nis).any() else np.full(frames.size, np.nan),
        chi2_interval(MOCAP_DIM, n),
    )


@dataclass(frozen=True)
class Accuracy:
    """RMS errors over the runs and instants from from_s: attitude (deg, angle of the error
    rotation), position (m) and velocity (m/s) as vector norms, gyro bias (deg/s), accel bias
    (m/s^2); and the median bias convergence time (s after alignment; inf when a run never
    converges)."""

    att_deg: float
    pos_m: float
    vel_mps: float
    gyro_bias_degps: float
    accel_bias_mps2: float
    gyro_bias_converge_s: float
    accel_bias_converge_s: float


def _rms_norm(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(err**2, axis=-1))))


def _converge_time_s(
    t_s: np.ndarray, aligned: np.ndarray, err_norm: np.ndarray, limit: float
) -> float:
    above = np.flatnonzero(aligned & ~(err_norm < limit))
    t_align = t_s[np.flatnonzero(aligned)[0]]
    if above.size == 0:
        return 0.0
    if above[-1] == t_s.size - 1:
        return float("inf")
    return float(t_s[above[-1] + 1] - t_align)


def accuracy(record: FlightRecord, runs: Sequence[FilterRun], from_s: float) -> Accuracy:
    t_s = record.t_us * 1e-6
    window = t_s >= from_s
    err = np.concatenate([r.err[window] for r in runs])
    if not np.isfinite(err).all():
        raise ValueError("a run is not aligned over the whole accuracy window")
    gb_t = [
        _converge_time_s(t_s, r.aligned, np.linalg.norm(r.err[:, GYRO_BIAS], axis=1),
                         GYRO_BIAS_CONVERGED_RADPS)
        for r in runs
    ]  # fmt: skip
    ab_t = [
        _converge_time_s(t_s, r.aligned, np.linalg.norm(r.err[:, ACCEL_BIAS], axis=1),
                         ACCEL_BIAS_CONVERGED_MPS2)
        for r in runs
    ]  # fmt: skip
    return Accuracy(
        att_deg=float(np.rad2deg(_rms_norm(err[:, ATT]))),
        pos_m=_rms_norm(err[:, POS]),
        vel_mps=_rms_norm(err[:, VEL]),
        gyro_bias_degps=float(np.rad2deg(_rms_norm(err[:, GYRO_BIAS]))),
        accel_bias_mps2=_rms_norm(err[:, ACCEL_BIAS]),
        gyro_bias_converge_s=float(np.median(gb_t)),
        accel_bias_converge_s=float(np.median(ab_t)),
    )
