"""Magnetometer model: the earth's field at the arena's geodetic origin seen in body axes, with
hard and soft iron, motor-current interference, noise, quantisation and saturation."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sitl.sensors import validate


@dataclass(frozen=True, slots=True)
class EarthFieldConfig:
    """The arena's geodetic origin and the earth's magnetic field there.

    Defaults: the University of Essex, Colchester, UK (the UltraSwarm project's home), with
    approximate IGRF/WMM 2025 values: declination +1.0 deg (east), inclination 66.7 deg (down),
    total 0.490 gauss. Estimates — put a site's own WMM values here for real flights.
    """

    latitude_deg: float = 51.8766
    longitude_deg: float = 0.9460
    altitude_m: float = 30.0
    declination_deg: float = 1.0
    inclination_deg: float = 66.7
    strength_gauss: float = 0.490

    def __post_init__(self) -> None:
        lat = validate.finite("EarthFieldConfig.latitude_deg", self.latitude_deg)
        if not -90.0 <= lat <= 90.0:
            raise ValueError(f"EarthFieldConfig.latitude_deg must be in [-90, 90], got {lat}")
        lon = validate.finite("EarthFieldConfig.longitude_deg", self.longitude_deg)
        if not -180.0 <= lon <= 180.0:
            raise ValueError(f"EarthFieldConfig.longitude_deg must be in [-180, 180], got {lon}")
        validate.finite("EarthFieldConfig.altitude_m", self.altitude_m)
        dec = validate.finite("EarthFieldConfig.declination_deg", self.declination_deg)
        if not -180.0 <= dec <= 180.0:
            raise ValueError(f"EarthFieldConfig.declination_deg must be in [-180, 180], got {dec}")
        inc = validate.finite("EarthFieldConfig.inclination_deg", self.inclination_deg)
        if not -90.0 <= inc <= 90.0:
            raise ValueError(f"EarthFieldConfig.inclination_deg must be in [-90, 90], got {inc}")
        validate.positive("EarthFieldConfig.strength_gauss", self.strength_gauss)

    def field_ned_gauss(self) -> np.ndarray:
        """The field in arena NED, shape (3,): north, east, down (down positive in the northern
        hemisphere)."""
        dec = math.radians(self.declination_deg)
        inc = math.radians(self.inclination_deg)
        horizontal = self.strength_gauss * math.cos(inc)
        return np.array(
            [
                horizontal * math.cos(dec),
                horizontal * math.sin(dec),
                self.strength_gauss * math.sin(inc),
            ]
        )


def _identity() -> tuple[tuple[float, ...], ...]:
    return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True, slots=True)
class MagConfig:
    """HMC5883L class magnetometer, gauss in body FRD.

    measured = soft_iron @ B_frd + hard_iron + current_coeff * I_battery + noise, then quantised
    and clipped. The default hard iron and current coefficient are estimates of what is left after
    a sphere-fit calibration on a toy helicopter with its motor leads near the sensor.

    rate_hz: samples per second (must not exceed the HAL frame rate).
    noise_sigma_gauss: white noise per axis per sample (datasheet 2-5 mG).
    hard_iron_gauss: constant offset, shape (3,).
    soft_iron: 3x3 matrix applied to the true field (identity: none).
    current_coeff_gauss_per_a: interference per ampere of battery current, shape (3,).
    resolution_gauss: quantisation step (0.92 mG at the 1.3 Ga gain); 0 for none.
    saturation_gauss: full scale (+-8.1 Ga).
    dropout_prob: chance that a due sample is missing (None in the frame).
    latency_s: the reading describes the truth this long ago.
    """

    earth: EarthFieldConfig = field(default_factory=EarthFieldConfig)
    rate_hz: float = 100.0
    noise_sigma_gauss: float = 0.003
    hard_iron_gauss: tuple[float, float, float] = (0.004, -0.003, 0.002)
    soft_iron: tuple[tuple[float, ...], ...] = field(default_factory=_identity)
    current_coeff_gauss_per_a: tuple[float, float, float] = (0.0, 0.0, 0.002)
    resolution_gauss: float = 0.00092
    saturation_gauss: float = 8.1
    dropout_prob: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.earth, EarthFieldConfig):
            raise ValueError("MagConfig.earth must be an EarthFieldConfig")
        validate.positive("MagConfig.rate_hz", self.rate_hz)
        validate.non_negative("MagConfig.noise_sigma_gauss", self.noise_sigma_gauss)
        validate.vector("MagConfig.hard_iron_gauss", self.hard_iron_gauss, 3)
        rows = self.soft_iron
        if len(rows) != 3:
            raise ValueError(f"MagConfig.soft_iron must be 3x3, got {rows!r}")
        for row in rows:
            validate.vector("MagConfig.soft_iron", row, 3)
        if abs(np.linalg.det(np.array(rows, dtype=float))) < 1e-6:
            raise ValueError("MagConfig.soft_iron must be invertible")
        validate.vector("MagConfig.current_coeff_gauss_per_a", self.current_coeff_gauss_per_a, 3)
        validate.non_negative("MagConfig.resolution_gauss", self.resolution_gauss)
        validate.positive("MagConfig.saturation_gauss", self.saturation_gauss)
        validate.probability("MagConfig.dropout_prob", self.dropout_prob)
        validate.non_negative("MagConfig.latency_s", self.latency_s)


class MagModel:
    def __init__(self, config: MagConfig, rng: np.random.Generator):
        self.config = config
        self._rng = rng
        self._field_ned = config.earth.field_ned_gauss()
        self._soft = np.array(config.soft_iron, dtype=float)
        self._hard = np.array(config.hard_iron_gauss, dtype=float)
        self._coeff = np.array(config.current_coeff_gauss_per_a, dtype=float)

    def ideal_frd_gauss(self, R_ned_frd: np.ndarray) -> np.ndarray:
        """The earth's field in body axes, no disturbances, shape (3,)."""
        return R_ned_frd.T @ self._field_ned

    def sample(self, R_ned_frd: np.ndarray, current_a: float) -> np.ndarray | None:
        """One reading in gauss FRD, shape (3,), or None for a dropout."""
        cfg = self.config
        # Draw every random number whatever the outcome, so one config change (say dropouts)
        # does not reshuffle the noise of the rest of the run.
        noise = self._rng.standard_normal(3) * cfg.noise_sigma_gauss
        dropped = self._rng.random() < cfg.dropout_prob
        if dropped:
            return None
        return self.measure(self.ideal_frd_gauss(R_ned_frd), current_a, noise)

    def measure(
        self, ideal_frd_gauss: np.ndarray, current_a: float | np.ndarray, noise_gauss: np.ndarray
    ) -> np.ndarray:
        """Readings from ideal body-axis fields, shape (3,) or (N, 3), the battery currents (A,
        scalar or shape (N,)) and the white noise already scaled to gauss (same shape as the
        fields): iron, interference, noise, quantisation, saturation."""
        cfg = self.config
        b = (
            ideal_frd_gauss @ self._soft.T
            + self._hard
            + self._coeff * np.asarray(current_a)[..., None]
        )
        b = b + noise_gauss
        if cfg.resolution_gauss > 0.0:
            b = np.round(b / cfg.resolution_gauss) * cfg.resolution_gauss
        return np.clip(b, -cfg.saturation_gauss, cfg.saturation_gauss)
