"""IMU noise: measured noise density and bias random walk of long static recordings match their
settings (Allan variance fit, as Kalibr's calibration does), turn-on bias and saturation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flightcore.constants import STANDARD_GRAVITY_MPS2
from sitl.sensors import ImuConfig, ImuModel, TriadNoise, TriadNoiseConfig
from sitl.sensors.allan import fit_white_and_random_walk, overlapping_allan_variance
from sitl.sensors.imu import (
    MEMSENSE_ACCEL,
    MEMSENSE_GYRO,
    MPU6000_ACCEL,
    MPU6000_GYRO,
)

pytestmark = pytest.mark.unit


def _measure(config: TriadNoiseConfig, hours: float, rate_hz: float, seed: int):
    dt_s = 1.0 / rate_hz
    n = int(hours * 3600 * rate_hz)
    noise = TriadNoise(config, np.random.default_rng(seed))
    # A static recording: the ideal reading is constant (zero here; the turn-on bias is constant
    # and drops out of the Allan variance).
    y = noise.apply(np.zeros((n, 3)), dt_s)
    m = np.unique(np.logspace(0, math.log10(n / 10), 40).astype(int))
    avar = overlapping_allan_variance(y, dt_s, m).mean(axis=1)  # three axes pooled
    return fit_white_and_random_walk(m * dt_s, avar)


# The random walk is the slow part: the record must be thousands of crossover times
# sqrt(3) N / K long (39 s for the MPU-6000 gyro, 13 s for the Memsense gyro) for the K estimate
# to scatter by only about 2 % (1 sigma) between seeds. 10 Hz keeps such records cheap; the
# continuous-time parameters do not depend on the rate (the white sigma's scaling with the rate is
# tested below).
@pytest.mark.parametrize(
    ("name", "config", "hours"),
    [
        ("mpu6000 gyro", MPU6000_GYRO, 30.0),
        ("mpu6000 accel", MPU6000_ACCEL, 30.0),
        ("memsense gyro", MEMSENSE_GYRO, 10.0),
        ("memsense accel", MEMSENSE_ACCEL, 10.0),
    ],
)
def test_noise_density_and_random_walk_match_settings(name, config, hours):
    density, walk = _measure(config, hours, rate_hz=10.0, seed=3)
    assert density == pytest.approx(config.noise_density, rel=0.10), name
    assert walk == pytest.approx(config.random_walk, rel=0.10), name


def test_per_sample_white_sigma_is_density_times_sqrt_rate():
    cfg = TriadNoiseConfig(noise_density=0.01, random_walk=0.0, turn_on_bias_max=0.0,
                           saturation=1e3)  # fmt: skip
    for rate_hz in (50.0, 400.0):
        y = TriadNoise(cfg, np.random.default_rng(1)).apply(np.zeros((200_000, 3)), 1 / rate_hz)
        assert np.std(y) == pytest.approx(0.01 * math.sqrt(rate_hz), rel=0.01)


def test_random_walk_step_sigma_is_k_sqrt_dt():
    cfg = TriadNoiseConfig(noise_density=0.0, random_walk=0.02, turn_on_bias_max=0.0,
                           saturation=1e3)  # fmt: skip
    dt_s = 0.005
    y = TriadNoise(cfg, np.random.default_rng(2)).apply(np.zeros((200_000, 3)), dt_s)
    assert np.std(np.diff(y, axis=0)) == pytest.approx(0.02 * math.sqrt(dt_s), rel=0.01)


def test_turn_on_bias_within_limit_and_differs_by_seed():
    biases = [TriadNoise(MPU6000_GYRO, np.random.default_rng(s)).bias for s in range(200)]
    b = np.array(biases)
    limit = MPU6000_GYRO.turn_on_bias_max
    assert np.all(np.abs(b) <= limit)
    # Uniform in [-limit, limit]: standard deviation limit / sqrt(3).
    assert np.std(b) == pytest.approx(limit / math.sqrt(3), rel=0.1)


def test_readings_saturate_at_full_scale():
    imu = ImuModel(ImuConfig.preset("mpu6000"), np.random.default_rng(0))
    gyro, accel = imu.sample(np.array([100.0, -100.0, 1.0]), np.array([0.0, 0.0, -300.0]), 0.005)
    assert gyro[0] == pytest.approx(math.radians(2000.0))
    assert gyro[1] == pytest.approx(-math.radians(2000.0))
    assert accel[2] == pytest.approx(-16 * STANDARD_GRAVITY_MPS2)


def test_memsense_is_far_noisier_than_mpu6000():
    assert MEMSENSE_GYRO.noise_density > 10 * MPU6000_GYRO.noise_density


def test_bad_noise_config_names_the_field():
    with pytest.raises(ValueError, match="noise_density"):
        replace(MPU6000_GYRO, noise_density=-1.0)
    with pytest.raises(ValueError, match="saturation"):
        replace(MPU6000_GYRO, saturation=0.0)
    with pytest.raises(ValueError, match="latency_s"):
        ImuConfig(latency_s=float("nan"))
    with pytest.raises(ValueError, match="preset"):
        ImuConfig.preset("adxl")


def test_bad_input_changes_no_state():
    imu = ImuModel(ImuConfig.preset("mpu6000"), np.random.default_rng(0))
    before = imu.gyro.bias.copy(), imu.accel.bias.copy()
    with pytest.raises(ValueError):
        imu.sample(np.zeros(3), np.array([0.0, np.nan, 0.0]), 0.005)
    with pytest.raises(ValueError):
        imu.sample(np.zeros(3), np.zeros(3), 0.0)
    assert np.array_equal(imu.gyro.bias, before[0]) and np.array_equal(imu.accel.bias, before[1])


def test_allan_fit_rejects_bad_input():
    with pytest.raises(ValueError):
        overlapping_allan_variance(np.zeros(10), 0.01, np.array([5]))
    with pytest.raises(ValueError):
        fit_white_and_random_walk(np.array([1.0, 2.0]), np.array([1.0, 0.0]))


def test_sample_by_sample_equals_one_batch():
    ideal = np.random.default_rng(0).normal(size=(50, 3))
    one = TriadNoise(MEMSENSE_GYRO, np.random.default_rng(8))
    batch = TriadNoise(MEMSENSE_GYRO, np.random.default_rng(8))
    singles = np.array([one.apply(row, 0.01) for row in ideal])
    # The same random numbers; only the order of the bias additions differs (rounding).
    np.testing.assert_allclose(singles, batch.apply(ideal, 0.01), rtol=0, atol=1e-12)
    np.testing.assert_allclose(one.bias, batch.bias, rtol=0, atol=1e-12)
