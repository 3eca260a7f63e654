"""Identification: fit the acceleration model (design.model) and its linear baseline to flight
data, and score both by open-loop simulation on held-out flights.

Fit, as Abbeel et al. 2005: least squares of each channel's learned acceleration on its
regressors, with the demand lags chosen on a grid (each lag enters a few channels only, so the
grid is per channel group); then the whole parameter vector refined on multi-step simulation
error (scipy least squares over many seeded segments of the training flights).

One-step targets are central differences of the estimate (see _targets); the multi-step
refinement then removes what that approximation of the discrete model leaves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from design.flightdata import FlightData, FlightDataError
from design.model import (
    CHANNELS,
    COEFF_NAMES,
    LAG_NAMES,
    AccelModel,
    ModelState,
    bar_filter,
    lag_filter,
    regressor_matrix,
)
from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import quat_to_euler, quat_to_rotmat

HORIZONS_S = (0.1, 0.5, 1.0, 2.0)
LAG_GRID_S = (0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.13, 0.16, 0.2, 0.25, 0.3, 0.4)
BAR_GRID_S = (0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 6.4)
# Which lag each channel's regressors use (the grid search picks each group's lag on its channels).
WARM_UP_S = 1.0  # a filter started on the first demand has forgotten its start by then
LAG_GROUPS = {"tau_coll": ("w",), "tau_cyc": ("u", "v", "p", "q"), "tau_yaw": ("r",)}


@dataclass
class _Targets:
    """Samples 1..T-2 (central differences): states at k, learned-part targets around k."""

    vel: np.ndarray  # (T-2, 3) body velocity at k
    omega: np.ndarray  # (T-2, 3)
    force: np.ndarray  # (T-2, 3) learned-part target
    alpha: np.ndarray  # (T-2, 3)
    demand: np.ndarray  # (T, 4)
    rates: np.ndarray  # (T, 3): every recorded rate, for the bar filter
    skip: int = 0

    def after(self, k: int) -> _Targets:
        return _Targets(
            self.vel[k:], self.omega[k:], self.force[k:], self.alpha[k:], self.demand,
            self.rates, self.skip + k,
        )  # fmt: skip

    def bar(self, tau_bar_s: float, dt_s: float) -> np.ndarray:
        """The bar states around each sample (the mean over the two steps spanned)."""
        b = bar_filter(self.rates, tau_bar_s, dt_s)
        return (0.5 * (b[1:-1] + b[:-2]))[self.skip :]

    def lags(self, taus_s: np.ndarray, dt_s: float) -> np.ndarray:
        """The lagged demands acting around each sample: the mean of the model's lag states
        over the two steps the central difference spans."""
        lag = lag_filter(self.demand, taus_s, dt_s)
        return (0.5 * (lag[1:-1] + lag[:-2]))[self.skip :]


def _targets(d: FlightData) -> _Targets:
    """Central differences: the measurement noise of sample k is then in the regressors but not
    in the target, so closed-loop data (where rates and demands are correlated) is not biased
    by it. The learned linear part is the specific force R^T (a_ned - g_ned) in body axes."""
    dt = d.dt_s
    r = quat_to_rotmat(d.q_ned_frd)
    a_ned = (d.vel_ned_mps[2:] - d.vel_ned_mps[:-2]) / (2.0 * dt)
    a_ned[:, 2] -= STANDARD_GRAVITY_MPS2
    force = np.einsum("tji,tj->ti", r[1:-1], a_ned)
    om = d.omega_frd_radps
    alpha = (om[2:] - om[:-2]) / (2.0 * dt)
    return _Targets(d.vel_frd_mps[1:-1], om[1:-1], force, alpha, d.demand, om)


def _channel_target(t: _Targets, ch: str) -> np.ndarray:
    i = "uvwpqr".index(ch)
    return t.force[:, i] if i < 3 else t.alpha[:, i - 3]


def check_datasets(datasets: Sequence[FlightData]) -> None:
    """Every log long enough; every axis excited in the data taken together."""
    if not datasets:
        raise FlightDataError("no flight data given")
    for d in datasets:
        d.check(axes=())  # length and finiteness of each; excitation over all together

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(d, name) for d in datasets])

    joined = FlightData(
        np.concatenate([d.t_s - d.t_s[0] + 1e6 * i for i, d in enumerate(datasets)]),
        cat("pos_ned_m"),
        cat("vel_ned_mps"),
        cat("q_ned_frd"),
        cat("omega_frd_radps"),
        cat("demand"),
        source=", ".join(d.source or "flight data" for d in datasets),
    )
    joined.check()


def fit_least_squares(datasets: Sequence[FlightData], airframe: str = "coax") -> AccelModel:
    """One-step least squares with the lags chosen on LAG_GRID_S."""
    check_datasets(datasets)
    dt = datasets[0].dt_s
    warm = round(WARM_UP_S / dt)
    targets = [_targets(d).after(warm) for d in datasets]
    taus = np.array([0.0, 0.0, 0.0, 1.6])
    coeffs: dict[str, np.ndarray] = {}
    for lag_name, channels in LAG_GROUPS.items():
        uses_bar = any("b_roll" in CHANNELS[ch] or "b_pitch" in CHANNELS[ch] for ch in channels)
        best: tuple[float, np.ndarray, dict[str, np.ndarray]] | None = None
        for tau_bar in BAR_GRID_S if uses_bar else (taus[3],):
            bars = [t.bar(tau_bar, dt) for t in targets]
            for tau in LAG_GRID_S:
                trial = taus.copy()  # groups in order: the yaw channel sees the collective's lag
                trial[LAG_NAMES.index(lag_name)] = tau
                trial[3] = tau_bar
                lags = [t.lags(trial, dt) for t in targets]
                sse, fitted = 0.0, {}
                for ch in channels:
                    a = np.concatenate(
                        [regressor_matrix(ch, t.vel, t.omega, lag, bar)
                         for t, lag, bar in zip(targets, lags, bars, strict=True)]
                    )  # fmt: skip
                    y = np.concatenate([_channel_target(t, ch) for t in targets])
                    sol, *_ = np.linalg.lstsq(a, y, rcond=None)
                    res = y - a @ sol
                    # Each channel weighted by its target's spread: no unit dominates the choice.
                    sse += float(res @ res) / max(float(np.var(y)) * len(y), 1e-12)
                    fitted[ch] = sol
                if best is None or sse < best[0]:
                    best = (sse, trial, fitted)
        assert best is not None
        taus = best[1]
        coeffs.update(best[2])
    flat = np.concatenate([coeffs[ch] for ch in CHANNELS])
    return AccelModel(flat, taus, airframe=airframe)


# -- open-loop simulation from recorded flights ----------------------------------------------------


def segment_starts(d: FlightData, horizon_steps: int, n: int | None, seed: int = 0) -> np.ndarray:
    """Start indices of segments of horizon_steps that fit in d: all of them every half
    horizon, or n seeded random ones."""
    last = len(d) - horizon_steps - 1
    if last < 0:
        return np.zeros(0, dtype=int)
    if n is None:
        return np.arange(0, last + 1, max(horizon_steps // 2, 1))
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(last + 1, size=min(n, last + 1), replace=False))


def simulate_accel(
    model: AccelModel, d: FlightData, starts: np.ndarray, horizon_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop body velocity and rates (S, H+1, 3) from each start, under the recorded
    demands; index 0 is the recorded start state."""
    dt = d.dt_s
    lag = lag_filter(d.demand, model.taus_s, dt)
    # The lag state before step k's demand acts: the filtered value of step k - 1.
    prev = np.vstack([lag[:1], lag[:-1]])
    bar = bar_filter(d.omega_frd_radps, float(model.taus_s[3]), dt)
    s = ModelState(
        d.pos_ned_m[starts].copy(),
        d.vel_frd_mps[starts].copy(),
        d.q_ned_frd[starts].copy(),
        d.omega_frd_radps[starts].copy(),
        prev[starts].copy(),
        bar[starts].copy(),
    )
    vel = np.empty((len(starts), horizon_steps + 1, 3))
    om = np.empty_like(vel)
    vel[:, 0], om[:, 0] = s.vel_frd_mps, s.omega_frd_radps
    for k in range(horizon_steps):
        model.step(s, d.demand[starts + k], dt)
        vel[:, k + 1], om[:, k + 1] = s.vel_frd_mps, s.omega_frd_radps
    return vel, om


def _recorded(
    d: FlightData, starts: np.ndarray, horizon_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    idx = starts[:, None] + np.arange(horizon_steps + 1)[None, :]
    return d.vel_frd_mps[idx], d.omega_frd_radps[idx]


def refine_multistep(
    model: AccelModel,
    datasets: Sequence[FlightData],
    horizon_s: float = 1.0,
    segments_per_flight: int = 48,
    seed: int = 0,
    max_nfev: int = 40,
) -> AccelModel:
    """Refine coefficients and lags on open-loop simulation error over horizon_s (seeded
    segments), velocity error in m/s and rate error in rad/s weighted by their spreads."""
    dt = datasets[0].dt_s
    h = max(1, round(horizon_s / dt))
    plan = [
        (d, segment_starts(d, h, segments_per_flight, seed + i)) for i, d in enumerate(datasets)
    ]
    plan = [(d, s) for d, s in plan if len(s)]
    if not plan:
        raise FlightDataError(f"no flight is longer than the {horizon_s} s refinement horizon")
    v_scale = max(float(np.std(np.concatenate([d.vel_frd_mps for d, _ in plan]))), 1e-3)
    w_scale = max(float(np.std(np.concatenate([d.omega_frd_radps for d, _ in plan]))), 1e-3)
    recorded = [_recorded(d, s, h) for d, s in plan]
    stride = max(1, h // 20)

    def unpack(x: np.ndarray) -> AccelModel:
        taus = np.maximum(np.exp(x[len(COEFF_NAMES) :]) - 1e-3, 0.0)
        taus[3] = max(taus[3], 0.05)
        return model.with_params(x[: len(COEFF_NAMES)], taus)

    def residuals(x: np.ndarray) -> np.ndarray:
        m = unpack(x)
        out = []
        for (d, s), (rv, rw) in zip(plan, recorded, strict=True):
            with np.errstate(all="ignore"):
                v, w = simulate_accel(m, d, s, h)
            ev = (v - rv)[:, 1::stride] / v_scale
            ew = (w - rw)[:, 1::stride] / w_scale
            out += [ev.ravel(), ew.ravel()]
        r = np.concatenate(out)
        return np.where(np.isfinite(r), np.clip(r, -1e3, 1e3), 1e3)

    x0 = np.concatenate([model.coeffs, np.log(model.taus_s + 1e-3)])
    sol = least_squares(residuals, x0, loss="soft_l1", max_nfev=max_nfev, x_scale="jac")
    refined = unpack(sol.x)
    # Keep the refinement only when it really is better on the multi-step error.
    before = float(np.sum(residuals(x0) ** 2))
    after = float(np.sum(residuals(sol.x) ** 2))
    return refined if after < before else model


# -- the linear one-step baseline ------------------------------------------------------------------

LINEAR_STATE = ("u", "v", "w", "p", "q", "r", "phi", "theta")


@dataclass
class LinearModel:
    """x_{k+1} = A x_k + B (demand_k - hover) + c, x = LINEAR_STATE (body velocity, rates,
    roll, pitch): the linear one-step state-space baseline."""

    a: np.ndarray  # (8, 8)
    b: np.ndarray  # (8, 4)
    c: np.ndarray  # (8,)
    dt_s: float

    @staticmethod
    def state_of(d: FlightData) -> np.ndarray:
        euler = quat_to_euler(d.q_ned_frd)
        return np.hstack([d.vel_frd_mps, d.omega_frd_radps, euler[:, :2]])

    @classmethod
    def fit(cls, datasets: Sequence[FlightData]) -> LinearModel:
        check_datasets(datasets)
        xs, xn, us = [], [], []
        for d in datasets:
            x = cls.state_of(d)
            xs.append(x[:-1])
            xn.append(x[1:])
            us.append(_centred(d.demand[:-1]))
        x0, x1, u = np.vstack(xs), np.vstack(xn), np.vstack(us)
        reg = np.hstack([x0, u, np.ones((len(x0), 1))])
        sol, *_ = np.linalg.lstsq(reg, x1, rcond=None)
        n = len(LINEAR_STATE)
        return cls(sol[:n].T, sol[n : n + 4].T, sol[-1], datasets[0].dt_s)

    def simulate(
        self, d: FlightData, starts: np.ndarray, horizon_steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        x = self.state_of(d)[starts]
        u = _centred(d.demand)
        out = np.empty((len(starts), horizon_steps + 1, len(LINEAR_STATE)))
        out[:, 0] = x
        for k in range(horizon_steps):
            x = x @ self.a.T + u[starts + k] @ self.b.T + self.c
            out[:, k + 1] = x
        return out[..., 0:3], out[..., 3:6]

    def to_json(self) -> dict[str, object]:
        return {
            "kind": "linear-one-step",
            "state": list(LINEAR_STATE),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "c": self.c.tolist(),
            "dt_s": self.dt_s,
        }


def _centred(demand: np.ndarray) -> np.ndarray:
    u = np.asarray(demand, dtype=float).copy()
    u[:, 0] -= 1.0
    return u


# -- scoring ---------------------------------------------------------------------------------------


def open_loop_errors(
    simulate, datasets: Sequence[FlightData], horizons_s: Sequence[float] = HORIZONS_S
) -> dict[str, dict[str, float]]:
    """RMS open-loop error at each horizon over every segment of the held-out flights:
    {"0.1": {"vel_mps": .., "rate_radps": .., "steps": ..}, ...}. simulate(d, starts, h)
    returns body velocity and rates (S, h+1, 3)."""
    out: dict[str, dict[str, float]] = {}
    dt = datasets[0].dt_s
    h_max = max(round(h / dt) for h in horizons_s)
    ev: dict[float, list[np.ndarray]] = {h: [] for h in horizons_s}
    ew: dict[float, list[np.ndarray]] = {h: [] for h in horizons_s}
    for d in datasets:
        starts = segment_starts(d, h_max, None)
        if not len(starts):
            continue
        with np.errstate(all="ignore"):
            v, w = simulate(d, starts, h_max)
        rv, rw = _recorded(d, starts, h_max)
        for hz in horizons_s:
            k = round(hz / dt)
            ev[hz].append(np.linalg.norm(v[:, k] - rv[:, k], axis=-1))
            ew[hz].append(np.linalg.norm(w[:, k] - rw[:, k], axis=-1))
    for hz in horizons_s:
        if not ev[hz]:
            raise FlightDataError(f"no held-out flight is longer than {max(horizons_s)} s")
        e_v, e_w = np.concatenate(ev[hz]), np.concatenate(ew[hz])
        out[f"{hz:g}"] = {
            "steps": round(hz / dt),
            "vel_mps": float(np.sqrt(np.mean(np.minimum(e_v, 1e3) ** 2))),
            "rate_radps": float(np.sqrt(np.mean(np.minimum(e_w, 1e3) ** 2))),
        }
    return out
