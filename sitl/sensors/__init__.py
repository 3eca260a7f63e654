"""Sensor models of the SITL world: truth in, noisy HAL readings out.

    suite = SensorSuite(SensorConfig.preset("mpu6000"), seed=1, frame_hz=200.0)
    frame = suite.sample(truth, frame_index)      # an autopilot.hal.SensorFrame
    bank = SensorBank(config, seeds, frame_hz)     # N vehicles at once (the world's hot path)
    frames = bank.sample(rows, t_us, frame_index)  # rows: (N, 20) Airframe.truth_row() rows

A suite is a bank of one: a vehicle's frames are the same either way (sitl/sensors/bank.py).

Each model is pure (seeded numpy Generator, time from the caller) and configurable; defaults come
from docs/reference.md. `allan` measures noise density and bias random walk of recordings.
"""

from sitl.sensors.bank import SensorBank
from sitl.sensors.battery import BatteryConfig, BatteryModel
from sitl.sensors.config import SensorConfig
from sitl.sensors.imu import ImuConfig, ImuModel
from sitl.sensors.magnetometer import EarthFieldConfig, MagConfig, MagModel
from sitl.sensors.noise import TriadNoise, TriadNoiseConfig
from sitl.sensors.rotor_encoder import RotorEncoderConfig, RotorEncoderModel
from sitl.sensors.sonar import SonarConfig, SonarModel, slant_range_m
from sitl.sensors.suite import SensorSuite
from sitl.sensors.vibration import RotorVibration, VibrationConfig

__all__ = [
    "BatteryConfig",
    "BatteryModel",
    "EarthFieldConfig",
    "ImuConfig",
    "ImuModel",
    "MagConfig",
    "MagModel",
    "RotorEncoderConfig",
    "RotorEncoderModel",
    "RotorVibration",
    "SensorBank",
    "SensorConfig",
    "SensorSuite",
    "SonarConfig",
    "SonarModel",
    "TriadNoise",
    "TriadNoiseConfig",
    "VibrationConfig",
    "slant_range_m",
]
