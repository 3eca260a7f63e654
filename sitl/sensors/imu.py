"""IMU model: gyro and accelerometer triads with Kalibr-style noise, and the two presets.

Preset figures come from docs/reference.md. Where the datasheet gives a bias instability B
rather than a random-walk coefficient K, K is chosen so that the walk alone reaches an Allan
deviation of B at tau = 100 s: K = B * sqrt(3 / 100) (an estimate; datasheets do not give K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightcore.constants import STANDARD_GRAVITY_MPS2
from sitl.sensors import validate
from sitl.sensors.noise import TriadNoise, TriadNoiseConfig, triad_samples
from sitl.sensors.vibration import VibrationConfig

DEG = math.pi / 180.0
_B_TO_K = math.sqrt(3.0 / 100.0)

MPU6000_GYRO = TriadNoiseConfig(
    noise_density=8.7e-5,  # 0.005 deg/s/sqrt(Hz)
    random_walk=(4.6 * DEG / 3600.0) * _B_TO_K,  # bias instability 4.6 deg/h
    turn_on_bias_max=20.0 * DEG,  # ZRO tolerance +-20 deg/s
    saturation=2000.0 * DEG,  # +-2000 deg/s full scale
)
MPU6000_ACCEL = TriadNoiseConfig(
    noise_density=400e-6 * STANDARD_GRAVITY_MPS2,  # 400 ug/sqrt(Hz)
    random_walk=36e-6 * STANDARD_GRAVITY_MPS2 * _B_TO_K,  # bias instability 36 ug
    turn_on_bias_max=50e-3 * STANDARD_GRAVITY_MPS2,  # +-50 mg zero-g offset
    saturation=16.0 * STANDARD_GRAVITY_MPS2,  # +-16 g full scale
)
# Memsense nIMU (the paper's IMU): gyro 0.36-0.56 deg/s 1-sigma at 50 Hz bandwidth, so a density
# of 0.46 / sqrt(50) deg/s/sqrt(Hz). Its accelerometer and bias figures are estimates (10 mg
# 1-sigma at 50 Hz, bias instabilities 0.05 deg/s and 1 mg, +-300 deg/s and +-10 g variants).
MEMSENSE_GYRO = TriadNoiseConfig(
    noise_density=0.46 * DEG / math.sqrt(50.0),
    random_walk=0.05 * DEG * _B_TO_K,
    turn_on_bias_max=1.0 * DEG,
    saturation=300.0 * DEG,
)
MEMSENSE_ACCEL = TriadNoiseConfig(
    noise_density=10e-3 * STANDARD_GRAVITY_MPS2 / math.sqrt(50.0),
    random_walk=1e-3 * STANDARD_GRAVITY_MPS2 * _B_TO_K,
    turn_on_bias_max=30e-3 * STANDARD_GRAVITY_MPS2,
    saturation=10.0 * STANDARD_GRAVITY_MPS2,
)


@dataclass(frozen=True, slots=True)
class ImuConfig:
    """gyro in rad/s, accel in m/s^2 (see TriadNoiseConfig); latency_s: the reading describes the
    truth this long ago (whole HAL frames: the newest truth at least this old); vibration: rotor
    vibration (off by default). The IMU is sampled once per HAL frame, so its sample rate is the
    frame rate."""

    gyro: TriadNoiseConfig = field(default_factory=lambda: MPU6000_GYRO)
    accel: TriadNoiseConfig = field(default_factory=lambda: MPU6000_ACCEL)
    latency_s: float = 0.0
    vibration: VibrationConfig = field(default_factory=VibrationConfig)

    def __post_init__(self) -> None:
        validate.non_negative("ImuConfig.latency_s", self.latency_s)
        for name in ("gyro", "accel"):
            if not isinstance(getattr(self, name), TriadNoiseConfig):
                raise ValueError(f"ImuConfig.{name} must be a TriadNoiseConfig")
        if not isinstance(self.vibration, VibrationConfig):
            raise ValueError("ImuConfig.vibration must be a VibrationConfig")

    @staticmethod
    def preset(name: str) -> ImuConfig:
        """ "mpu6000" (InvenSense MPU-6000 class) or "memsense" (Memsense nIMU, far noisier)."""
        if name == "mpu6000":
            return ImuConfig(MPU6000_GYRO, MPU6000_ACCEL)
        if name == "memsense":
            return ImuConfig(MEMSENSE_GYRO, MEMSENSE_ACCEL)
        raise ValueError(f"unknown IMU preset {name!r}: use 'mpu6000' or 'memsense'")


class ImuModel:
    """Gyro and accel readings from true body rates and specific force."""

    def __init__(self, config: ImuConfig, rng: np.random.Generator):
        self.config = config
        gyro_rng, accel_rng = rng.spawn(2)
        self.gyro = TriadNoise(config.gyro, gyro_rng)
        self.accel = TriadNoise(config.accel, accel_rng)

    def sample(
        self, omega_frd_radps: np.ndarray, accel_frd_mps2: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(gyro_frd_radps, accel_frd_mps2), each shape (3,) — or (n, 3) for n consecutive samples
        dt_s apart (long recordings)."""
        # Check both before either noise state moves: bad input changes nothing.
        gyro, single = triad_samples("omega_frd_radps", omega_frd_radps)
        accel, _ = triad_samples("accel_frd_mps2", accel_frd_mps2)
        if gyro.shape != accel.shape:
            raise ValueError(f"gyro and accel shapes differ: {gyro.shape} vs {accel.shape}")
        dt = validate.positive("dt_s", dt_s)
        return self.gyro.apply_checked(gyro, single, dt), self.accel.apply_checked(
            accel, single, dt
        )
