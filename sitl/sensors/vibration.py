"""Rotor vibration seen by the IMU: a once-per-revolution sinusoid per rotor (rotor imbalance),
its amplitude growing with the square of the rotor speed (an imbalance force m*r*omega^2).

Sampled at the HAL frame rate without an anti-alias filter, as a MEMS IMU read at a low rate
would be, so rotor frequencies above half the frame rate alias. Off by default (amplitudes 0);
a toy helicopter's airframe typically shows 0.5-3 m/s^2 at the IMU (an estimate, mount-dependent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.sensors import validate


@dataclass(frozen=True, slots=True)
class VibrationConfig:
    """accel_mps2, gyro_radps: amplitude per rotor at ref_rotor_speed_radps.
    direction_frd: body direction of the vibration (normalised here), shape (3,).
    """

    accel_mps2: float = 0.0
    gyro_radps: float = 0.0
    ref_rotor_speed_radps: float = 220.0
    direction_frd: tuple[float, float, float] = (0.4, 0.4, 0.82)

    def __post_init__(self) -> None:
        validate.non_negative("VibrationConfig.accel_mps2", self.accel_mps2)
        validate.non_negative("VibrationConfig.gyro_radps", self.gyro_radps)
        validate.positive("VibrationConfig.ref_rotor_speed_radps", self.ref_rotor_speed_radps)
        d = validate.vector("VibrationConfig.direction_frd", self.direction_frd, 3)
        if math.hypot(*d) == 0.0:
            raise ValueError("VibrationConfig.direction_frd must not be zero")

    @property
    def enabled(self) -> bool:
        return self.accel_mps2 > 0.0 or self.gyro_radps > 0.0


class RotorVibration:
    """The two rotors' phases; step() advances them and gives (accel, gyro) disturbances."""

    def __init__(self, config: VibrationConfig, rng: np.random.Generator):
        self.config = config
        d = np.array(config.direction_frd, dtype=float)
        self._dir = d / np.linalg.norm(d)
        self._phase_rad = rng.uniform(0.0, 2.0 * math.pi, size=2)

    def step(
        self, rotor_speed_radps: tuple[float, float], dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Disturbances at this sample, shape (3,) each, then the phases move on by omega*dt."""
        cfg = self.config
        omega = np.abs(np.asarray(rotor_speed_radps, dtype=float))
        scale = (omega / cfg.ref_rotor_speed_radps) ** 2
        wave = float(np.sum(scale * np.sin(self._phase_rad)))
        self._phase_rad = (self._phase_rad + omega * dt_s) % (2.0 * math.pi)
        return self._dir * (cfg.accel_mps2 * wave), self._dir * (cfg.gyro_radps * wave)
