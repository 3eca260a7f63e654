"""Rotor-speed encoders: quantised, slightly noisy readings of both rotor speeds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl.sensors import validate


@dataclass(frozen=True, slots=True)
class RotorEncoderConfig:
    """rate_hz: readings per second, held between readings (None: every HAL frame).
    resolution_radps: quantisation step (a few pulses per revolution counted over a gate time).
    noise_sigma_radps: white noise per reading before quantisation.
    latency_s: the reading describes the truth this long ago.
    """

    rate_hz: float | None = None
    resolution_radps: float = 1.0
    noise_sigma_radps: float = 0.5
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        if self.rate_hz is not None:
            validate.positive("RotorEncoderConfig.rate_hz", self.rate_hz)
        validate.non_negative("RotorEncoderConfig.resolution_radps", self.resolution_radps)
        validate.non_negative("RotorEncoderConfig.noise_sigma_radps", self.noise_sigma_radps)
        validate.non_negative("RotorEncoderConfig.latency_s", self.latency_s)


class RotorEncoderModel:
    def __init__(self, config: RotorEncoderConfig, rng: np.random.Generator):
        self.config = config
        self._rng = rng

    def sample(self, rotor_speed_radps: tuple[float, float]) -> tuple[float, float]:
        """(upper, lower) in rad/s; never negative (the encoders count pulses, not direction)."""
        cfg = self.config
        noisy = np.asarray(rotor_speed_radps, dtype=float) + self._rng.standard_normal(2) * (
            cfg.noise_sigma_radps
        )
        if cfg.resolution_radps > 0.0:
            noisy = np.round(noisy / cfg.resolution_radps) * cfg.resolution_radps
        noisy = np.maximum(noisy, 0.0)
        return float(noisy[0]), float(noisy[1])
