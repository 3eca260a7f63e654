"""Sonar altimeter model (SRF08 / MaxBotix class) looking along the body's down axis at a flat
floor: slant range h / (cos(roll) cos(pitch)), range-dependent noise, minimum and maximum range,
beam-tilt limit, dropouts and rotor-wash spikes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl.sensors import validate

BEYOND_MAX_NO_ECHO = "no_echo"
BEYOND_MAX_MAX_RANGE = "max_range"


@dataclass(frozen=True, slots=True)
class SonarConfig:
    """rate_hz: pings per second (10-15 Hz for this class; must not exceed the HAL frame rate).
    sigma_base_m + sigma_range_frac * range: 1-sigma range noise.
    min_range_m: closer targets read as min_range_m (the transducer's ring-down).
    max_range_m: targets beyond give no echo (None) or, with beyond_max="max_range", a reading of
        max_range_m — what some rangefinders report for "nothing".
    max_tilt_deg: beyond this angle between body down and the floor normal the specular echo
        misses the transducer: no echo.
    dropout_prob: chance of a missed echo per ping.
    spike_prob: chance per ping, while the rotors turn faster than spike_rotor_min_radps, of an
        early echo off rotor-wash turbulence: a reading uniform between min range and the truth.
    mount_frd_m: transducer position relative to the centre of gravity, body axes.
    floor_down_m: NED down coordinate of the floor (0: the arena floor).
    latency_s: the reading describes the truth this long ago.
    """

    rate_hz: float = 12.5
    sigma_base_m: float = 0.01
    sigma_range_frac: float = 0.01
    min_range_m: float = 0.03
    max_range_m: float = 6.0
    beyond_max: str = BEYOND_MAX_NO_ECHO
    max_tilt_deg: float = 25.0
    dropout_prob: float = 0.02
    spike_prob: float = 0.01
    spike_rotor_min_radps: float = 50.0
    mount_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    floor_down_m: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        validate.positive("SonarConfig.rate_hz", self.rate_hz)
        validate.non_negative("SonarConfig.sigma_base_m", self.sigma_base_m)
        validate.non_negative("SonarConfig.sigma_range_frac", self.sigma_range_frac)
        validate.non_negative("SonarConfig.min_range_m", self.min_range_m)
        if validate.positive("SonarConfig.max_range_m", self.max_range_m) <= self.min_range_m:
            raise ValueError("SonarConfig.max_range_m must exceed min_range_m")
        if self.beyond_max not in (BEYOND_MAX_NO_ECHO, BEYOND_MAX_MAX_RANGE):
            raise ValueError(
                f"SonarConfig.beyond_max must be {BEYOND_MAX_NO_ECHO!r} or "
                f"{BEYOND_MAX_MAX_RANGE!r}, got {self.beyond_max!r}"
            )
        tilt = validate.positive("SonarConfig.max_tilt_deg", self.max_tilt_deg)
        if tilt >= 90.0:
            raise ValueError(f"SonarConfig.max_tilt_deg must be below 90, got {tilt}")
        validate.probability("SonarConfig.dropout_prob", self.dropout_prob)
        validate.probability("SonarConfig.spike_prob", self.spike_prob)
        validate.non_negative("SonarConfig.spike_rotor_min_radps", self.spike_rotor_min_radps)
        validate.vector("SonarConfig.mount_frd_m", self.mount_frd_m, 3)
        validate.finite("SonarConfig.floor_down_m", self.floor_down_m)
        validate.non_negative("SonarConfig.latency_s", self.latency_s)


def slant_range_m(
    pos_ned_m: np.ndarray, R_ned_frd: np.ndarray, mount_frd_m: np.ndarray, floor_down_m: float
) -> tuple[float, float]:
    """(true slant range along body down to the floor, cos of the beam's tilt from vertical).

    The beam's direction in NED is R_ned_frd's third column; its down component is
    cos(roll)*cos(pitch). The range is inf when the beam does not point at the floor or the
    transducer is below it.
    """
    sensor_ned = pos_ned_m + R_ned_frd @ mount_frd_m
    height_m = floor_down_m - sensor_ned[2]
    cos_tilt = float(R_ned_frd[2, 2])
    if cos_tilt <= 0.0 or height_m < 0.0:
        return float("inf"), cos_tilt
    return float(height_m / cos_tilt), cos_tilt


class SonarModel:
    def __init__(self, config: SonarConfig, rng: np.random.Generator):
        self.config = config
        self._rng = rng
        self._mount = np.array(config.mount_frd_m, dtype=float)
        self._cos_max_tilt = float(np.cos(np.radians(config.max_tilt_deg)))

    def sample(
        self, pos_ned_m: np.ndarray, R_ned_frd: np.ndarray, rotor_speed_radps: tuple[float, float]
    ) -> float | None:
        """One ping's range in metres, or None for no echo."""
        cfg = self.config
        # Fixed draws per ping keep the noise streams aligned across config changes.
        u_drop, u_spike, u_spike_range = self._rng.random(3)
        gauss = float(self._rng.standard_normal())
        true_m, cos_tilt = slant_range_m(pos_ned_m, R_ned_frd, self._mount, cfg.floor_down_m)
        return ping_m(
            cfg, self._cos_max_tilt, true_m, cos_tilt, max(rotor_speed_radps),
            float(u_drop), float(u_spike), float(u_spike_range), gauss,
        )  # fmt: skip


def ping_m(
    cfg: SonarConfig,
    cos_max_tilt: float,
    true_m: float,
    cos_tilt: float,
    rotor_max_radps: float,
    u_drop: float,
    u_spike: float,
    u_spike_range: float,
    gauss: float,
) -> float | None:
    """One ping's reading in metres (None: no echo) from the true slant range, the beam's cos
    tilt, the faster rotor's speed and the ping's draws (three uniforms in [0, 1), one standard
    normal)."""
    if u_drop < cfg.dropout_prob or cos_tilt < cos_max_tilt:
        return None
    if true_m > cfg.max_range_m:
        return cfg.max_range_m if cfg.beyond_max == BEYOND_MAX_MAX_RANGE else None
    if rotor_max_radps > cfg.spike_rotor_min_radps and u_spike < cfg.spike_prob:
        measured = cfg.min_range_m + u_spike_range * max(true_m - cfg.min_range_m, 0.0)
    else:
        measured = true_m + gauss * (cfg.sigma_base_m + cfg.sigma_range_frac * true_m)
    return float(min(max(measured, cfg.min_range_m), cfg.max_range_m))
