"""Kalibr-style noise for a three-axis inertial sensor: white noise, bias random walk, turn-on
bias, saturation.

Continuous-time parameters, discretised at the sample interval dt (Kalibr's IMU noise model):
    per-sample white sigma       = noise_density * sqrt(1 / dt)
    bias random-walk step sigma  = random_walk * sqrt(dt)
so a recording's Allan deviation is N / sqrt(tau) at short tau and K * sqrt(tau / 3) at long tau.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.sensors import validate


@dataclass(frozen=True, slots=True)
class TriadNoiseConfig:
    """One triad (gyro or accel), in the sensor's SI unit u (rad/s or m/s^2).

    noise_density: white noise density N, u/sqrt(Hz).
    random_walk: bias random-walk coefficient K, u*sqrt(Hz) (i.e. u/s/sqrt(Hz)).
    turn_on_bias_max: each axis starts with a bias drawn uniformly in [-max, max], u.
    saturation: readings are clipped to [-saturation, saturation], u.
    """

    noise_density: float
    random_walk: float
    turn_on_bias_max: float
    saturation: float

    def __post_init__(self) -> None:
        validate.non_negative("TriadNoiseConfig.noise_density", self.noise_density)
        validate.non_negative("TriadNoiseConfig.random_walk", self.random_walk)
        validate.non_negative("TriadNoiseConfig.turn_on_bias_max", self.turn_on_bias_max)
        validate.positive("TriadNoiseConfig.saturation", self.saturation)


def triad_samples(name: str, values: np.ndarray) -> tuple[np.ndarray, bool]:
    """values as a finite (n, 3) float array, and whether it was a single (3,) sample."""
    x = np.asarray(values, dtype=float)
    single = x.ndim == 1
    if single:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] == 0 or not np.isfinite(x).all():
        raise ValueError(f"{name} must be finite with shape (n, 3) or (3,), got {x.shape}")
    return x, single


class TriadNoise:
    """The noise state of one triad: its current bias, shape (3,)."""

    def __init__(self, config: TriadNoiseConfig, rng: np.random.Generator):
        self.config = config
        self._rng = rng
        m = config.turn_on_bias_max
        self.bias = rng.uniform(-m, m, size=3) if m > 0.0 else np.zeros(3)

    def apply(self, ideal: np.ndarray, dt_s: float) -> np.ndarray:
        """Measured values for consecutive ideal values, shape (n, 3) (or (3,) for one sample),
        one sample every dt_s seconds. Each sample carries the bias of its own instant; the bias
        then walks one step. Vectorised so that long recordings (hours) are cheap."""
        dt = validate.positive("dt_s", dt_s)
        x, single = triad_samples("ideal", ideal)
        return self.apply_checked(x, single, dt)

    def apply_checked(self, x: np.ndarray, single: bool, dt_s: float) -> np.ndarray:
        """apply() for input already checked by triad_samples and a dt_s > 0 (the per-frame
        path: the suite checks its inputs once)."""
        n = x.shape[0]
        cfg = self.config
        # One draw per sample for white noise and bias step together, so a run's noise is the
        # same whether it is made sample by sample or as one batch of the same length.
        z = self._rng.standard_normal((n, 6))
        out = x + self.bias + z[:, :3] * (cfg.noise_density / math.sqrt(dt_s))
        steps = z[:, 3:] * (cfg.random_walk * math.sqrt(dt_s))
        if n == 1:
            self.bias = self.bias + steps[0]
        else:
            walk = np.cumsum(steps, axis=0)
            # The bias seen by sample k is the bias before step k: an exclusive cumulative sum.
            out[1:] += walk[:-1]
            self.bias = self.bias + walk[-1]
        np.clip(out, -cfg.saturation, cfg.saturation, out=out)
        return out[0] if single else out
