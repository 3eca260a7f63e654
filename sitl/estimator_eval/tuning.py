"""The estimator tuning for each IMU preset, derived from the preset's datasheet figures.

The autopilot's ESTIMATION_PARAMS defaults are this tuning for the MPU-6000 preset (a unit test
holds the two together); a vehicle with the Memsense IMU gets its own noise figures. The gyro
noise density is never set below GYRO_INTEGRATION_FLOOR: the filter integrates 100 Hz point
samples of the airframe's rates, and that integration error is process noise the datasheet does
not show (measured by NEES in docs/estimation.md).
"""

from __future__ import annotations

import math

from sitl.sensors.config import PRESETS
from sitl.sensors.imu import ImuConfig

GYRO_INTEGRATION_FLOOR = 3.5e-4  # rad/s/sqrt(Hz)
EARTH_RATE_RADPS = 7.292e-5
# The gyro bias the filter tracks in flight also absorbs the systematic part of the integration
# error (sampling, coning); chosen by the NEES of 30 seeded flights (docs/estimation.md).
INFLIGHT_GYRO_BIAS_OFFSET_RADPS = 1.6e-4  # rad/s


def tuning_for(preset: str) -> dict[str, float]:
    """Estimator parameters (ESTIMATION_PARAMS names) for IMU preset `preset`."""
    if preset not in PRESETS:
        raise ValueError(f"unknown sensor preset {preset!r}: use one of {PRESETS}")
    imu = ImuConfig.preset(preset)
    return {
        "EKF_GYR_NOISE": max(imu.gyro.noise_density, GYRO_INTEGRATION_FLOOR),
        "EKF_ACC_NOISE": imu.accel.noise_density,
        "EKF_GYR_B_NOISE": imu.gyro.random_walk,
        # The ground alignment's gyro-bias 1-sigma after 1 s still: the mean of white noise
        # (density / sqrt(1 s)) beside the Earth's rate a still gyro also reads and the offset
        # of the bias the filter tracks in flight from the sensor's own.
        "EKF_GB_ALIGN": math.hypot(
            imu.gyro.noise_density, EARTH_RATE_RADPS, INFLIGHT_GYRO_BIAS_OFFSET_RADPS
        ),
        "EKF_ACC_B_NOISE": imu.accel.random_walk,
        # A uniform turn-on bias in [-m, m] has a standard deviation m / sqrt(3). (The gyro's
        # turn-on bias needs no prior: the ground alignment measures it.)
        "EKF_AB_INIT": max(imu.accel.turn_on_bias_max / math.sqrt(3.0), 1e-4),
    }
