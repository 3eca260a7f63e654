"""Replay a recorded flight through a NavigationFilter and judge it against the truth.

For each run of a FlightRecord the filter is fed exactly what the autopilot's runtime would feed
it (IMU every frame, mocap at its delivery frame stamped with its capture time, magnetometer and
sonar when sampled), and after every frame the estimation error against the truth is taken in the
filter's own state layout, so its normalised estimation error squared (NEES) can be formed:

    e = [pos_true - pos_est, vel_true - vel_est, δθ, b_g,true - b_g,est, b_a,true - b_a,est]
    δθ = rotvec(q_est^-1 ⊗ q_true)      (body axes, as the filter's error state)
    NEES = e^T P^-1 e                    (15 degrees of freedom if the filter is consistent)

Mocap innovations give the NIS y^T S^-1 y (4 degrees of freedom) of every mocap update that
reached the gate.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
from autopilot.estimation.process_model import ACCEL_BIAS, ATT, GYRO_BIAS, POS, VEL
from autopilot.params import ParamRegistry
from flightcore.rotation import quat_conjugate, quat_multiply, rotvec_from_quat
from sitl.estimator_eval.recording import FlightRecord

STATE_DIM = 15
MOCAP_DIM = 4


@dataclass
class FilterRun:
    """One run of one filter over one recorded flight, per frame k (K frames).

    aligned (K,) bool; err (K, 15) the error e of the module docstring (NaN before alignment);
    nees (K,) (NaN before alignment); sigma (K, 15) the filter's own 1-sigma of each state;
    mocap_nis (M,) of the gated mocap updates and mocap_nis_frame (M,) their frame; counts of
    updates fused and rejected per kind; healthy (K,) the estimator's own verdict.
    """

    aligned: np.ndarray
    err: np.ndarray
    nees: np.ndarray
    sigma: np.ndarray
    healthy: np.ndarray
    mocap_nis: np.ndarray
    mocap_nis_frame: np.ndarray
    fused: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)


def make_registry(overrides: Mapping[str, float] | None = None) -> ParamRegistry:
    """The estimator's default parameters with `overrides` set (names of ESTIMATION_PARAMS)."""
    registry = ParamRegistry(ESTIMATION_PARAMS)
    for name, value in (overrides or {}).items():
        registry.set(name, float(value))
    return registry


def replay(
    record: FlightRecord,
    run: int,
    *,
    form: str = "ukf",
    compiled: bool | None = None,
    params: Mapping[str, float] | None = None,
    with_mocap: bool = True,
    mocap_until_s: float | None = None,
    observe: Callable[[int, NavigationFilter], None] | None = None,
) -> FilterRun:
    """Feed run `run` of `record` to a fresh NavigationFilter(form=form, compiled=compiled) with
    the default parameters changed by `params`. with_mocap False: magnetometer yaw, no position
    source. mocap_until_s: mocap stops (the arena loses the vehicle) at this sim time, s.
    observe(k, filter): called after every frame k's updates (to look at the filter itself)."""
    if not 0 <= run < record.n_runs:
        raise ValueError(f"run {run} not in 0..{record.n_runs - 1}")
    nf = NavigationFilter(make_registry(params), form=form, compiled=compiled)
    k_frames = record.n_frames
    err = np.full((k_frames, STATE_DIM), np.nan)
    sigma = np.full((k_frames, STATE_DIM), np.nan)
    nees = np.full(k_frames, np.nan)
    aligned = np.zeros(k_frames, dtype=bool)
    healthy = np.zeros(k_frames, dtype=bool)
    nis, nis_frame = [], []
    fused = {"mocap": 0, "mag": 0, "sonar": 0}
    track = record.mocap[run]
    m = 0
    for k in range(k_frames):
        t_us = int(record.t_us[k])
        nf.predict(t_us, record.gyro_frd_radps[run, k], record.accel_frd_mps2[run, k])
        while m < track.capture_t_us.shape[0] and track.delivered_frame[m] <= k:
            capture = int(track.capture_t_us[m])
            if with_mocap and (mocap_until_s is None or capture < mocap_until_s * 1e6):
                before = nf.innovation("mocap")
                fused["mocap"] += nf.update_mocap(capture, track.pos_ned_m[m], track.q_ned_frd[m])
                inno = nf.innovation("mocap")
                if inno is not None and (before is None or inno.count != before.count):
                    nis.append(inno.nis)
                    nis_frame.append(k)
            m += 1
        mag = record.mag_frd_gauss[run, k]
        if np.isfinite(mag).all():
            fused["mag"] += nf.update_mag(t_us, mag)
        rng = record.sonar_range_m[run, k]
        if np.isfinite(rng):
            fused["sonar"] += nf.update_sonar(t_us, float(rng))
        if observe is not None:
            observe(k, nf)
        state = nf.nav_state()
        healthy[k] = state.health.healthy
        if not nf.aligned:
            continue
        aligned[k] = True
        e = np.empty(STATE_DIM)
        e[POS] = record.pos_ned_m[run, k] - state.pos_ned_m
        e[VEL] = record.vel_ned_mps[run, k] - state.vel_ned_mps
        dq = quat_multiply(quat_conjugate(state.q_ned_frd), record.q_ned_frd[run, k])
        e[ATT] = rotvec_from_quat(dq)
        e[GYRO_BIAS] = record.gyro_bias_radps[run, k] - state.gyro_bias_radps
        e[ACCEL_BIAS] = record.accel_bias_mps2[run, k] - state.accel_bias_mps2
        p = nf.covariance
        err[k] = e
        sigma[k] = np.sqrt(np.diag(p))
        nees[k] = float(e @ np.linalg.solve(p, e))
    h = nf.nav_state().health
    rejected = {"mocap": h.mocap_rejected, "mag": h.mag_rejected, "sonar": h.sonar_rejected}
    return FilterRun(
        aligned,
        err,
        nees,
        sigma,
        healthy,
        np.array(nis),
        np.array(nis_frame, dtype=np.int64),
        fused,
        rejected,
    )
