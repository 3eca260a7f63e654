"""The batch sensor path: a SensorBank of N vehicles gives each vehicle exactly what a
SensorSuite (a bank of one) with its seed gives; block draws equal draws one by one; the IMU of
the bank is the single ImuModel's noise sample for sample; bad rows change nothing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flightcore.rotation import body_vector_form, quat_from_euler, quat_normalize, quat_to_rotmat
from sitl.sensors import ImuModel, SensorConfig, SensorSuite
from sitl.sensors.bank import ROW_LEN, SensorBank
from sitl.sensors.draws import BlockDraws, UniformFeed
from sitl.sensors.vibration import VibrationConfig
from sitl.truth import TruthState

pytestmark = pytest.mark.unit

FRAME_HZ = 200.0
SEEDS = (11, 12, 13, 14)


def busy_config() -> SensorConfig:
    """Every path on: latencies, vibration, odd rates, dropouts."""
    cfg = SensorConfig()
    return replace(
        cfg,
        imu=replace(
            cfg.imu, latency_s=0.012, vibration=VibrationConfig(accel_mps2=1.0, gyro_radps=0.05)
        ),
        mag=replace(cfg.mag, latency_s=0.02, dropout_prob=0.2, rate_hz=75.0),
        sonar=replace(cfg.sonar, latency_s=0.03, dropout_prob=0.1, spike_prob=0.1),
        rotor_encoder=replace(cfg.rotor_encoder, rate_hz=50.0, latency_s=0.01),
        battery=replace(cfg.battery, rate_hz=10.0),
    )


def flock_truth(vehicle: int, k: int) -> TruthState:
    """Vehicle `vehicle` at frame k: each flies its own rocking, climbing path."""
    roll = 0.3 * np.sin(0.05 * k + vehicle)
    pitch = 0.1 * np.cos(0.03 * k * (vehicle + 1))
    return TruthState(
        round(k * 1e6 / FRAME_HZ),
        np.array([0.1 * vehicle, -0.2, -0.5 - 0.003 * k]),
        np.array([0.0, 0.1, -0.6]),
        quat_from_euler(roll, pitch, 0.2 * vehicle),
        np.array([0.1, -0.2, 0.3 * vehicle]),
        np.array([0.2, 0.0, -9.8 + 0.01 * vehicle]),
        (200.0 + k % 7, 210.0 - vehicle),
        False,
        30.0 + vehicle,
    )


def row(t: TruthState) -> np.ndarray:
    r = np.empty(ROW_LEN)
    r[0:3], r[3:6], r[6:10] = t.pos_ned_m, t.vel_ned_mps, t.q_ned_frd
    r[10:13], r[13:16], r[16:18] = t.omega_frd_radps, t.accel_frd_mps2, t.rotor_speed_radps
    r[18], r[19] = t.power_w, float(t.on_ground)
    return r


def same_frame(a, b) -> bool:
    def eq(x, y):
        if x is None or y is None:
            return x is None and y is None
        return np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)

    return a.t_us == b.t_us and a.frame == b.frame and all(
        eq(getattr(a, f), getattr(b, f))
        for f in ("gyro_frd_radps", "accel_frd_mps2", "mag_frd_gauss", "sonar_range_m",
                  "rotor_speed_radps", "battery_voltage_v", "battery_current_a")
    )  # fmt: skip


def test_bank_of_many_equals_one_suite_per_vehicle():
    cfg = busy_config()
    bank = SensorBank(cfg, SEEDS, FRAME_HZ)
    suites = [SensorSuite(cfg, seed=s, frame_hz=FRAME_HZ) for s in SEEDS]
    seen = {"mag": 0, "mag_none": 0, "sonar": 0}
    for k in range(700):  # > 2 draw blocks of 256
        truths = [flock_truth(i, k) for i in range(len(SEEDS))]
        batch = bank.sample(np.array([row(t) for t in truths]), truths[0].t_us, k)
        for i, (suite, t) in enumerate(zip(suites, truths, strict=True)):
            single = suite.sample(t, k)
            assert same_frame(batch[i], single), (k, i)
        seen["mag"] += batch[0].mag_frd_gauss is not None
        seen["sonar"] += batch[0].sonar_range_m is not None
        seen["mag_none"] += batch[0].mag_frd_gauss is None
    assert seen["mag"] > 100 and seen["sonar"] > 10  # the comparison covered real readings
    # Vehicles differ: their own streams.
    assert not np.array_equal(batch[0].gyro_frd_radps, batch[1].gyro_frd_radps)


def test_bank_imu_is_the_imu_model_sample_by_sample():
    cfg = SensorConfig()
    suite = SensorSuite(cfg, seed=5, frame_hz=FRAME_HZ)
    imu_rng = np.random.default_rng(5).spawn(6)[0]
    model = ImuModel(cfg.imu, imu_rng)
    for k in range(300):
        t = flock_truth(0, k)
        frame = suite.sample(t, k)
        gyro, accel = model.sample(t.omega_frd_radps, t.accel_frd_mps2, 1.0 / FRAME_HZ)
        assert np.array_equal(frame.gyro_frd_radps, gyro)
        assert np.array_equal(frame.accel_frd_mps2, accel)


def test_bad_rows_raise_and_change_nothing():
    cfg = SensorConfig()
    clean = SensorBank(cfg, SEEDS[:2], FRAME_HZ)
    tried = SensorBank(cfg, SEEDS[:2], FRAME_HZ)
    good = np.array([row(flock_truth(i, 0)) for i in range(2)])
    bad_nan, bad_q, bad_shape = good.copy(), good.copy(), good[:1]
    bad_nan[1, 11] = np.nan
    bad_q[0, 6:10] = 0.0
    for bad in (bad_nan, bad_q, bad_shape):
        with pytest.raises(ValueError, match="truth rows"):
            tried.sample(bad, 0, 0)
    with pytest.raises(ValueError, match="frame"):
        tried.sample(good, 0, -1)
    a, b = clean.sample(good, 0, 0), tried.sample(good, 0, 0)
    assert all(same_frame(x, y) for x, y in zip(a, b, strict=True))
    with pytest.raises(ValueError, match="does not follow"):
        tried.sample(good, 0, 0)


@pytest.mark.parametrize("kind", ["normal", "uniform"])
def test_block_draws_equal_draws_one_by_one_whatever_the_block(kind):
    def one_by_one(seed: int, n: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        draw = rng.standard_normal if kind == "normal" else rng.random
        return np.array([draw(3) for _ in range(n)])

    for block in (1, 7, 256):
        table = BlockDraws(3, kind, block)
        for seed in (1, 2, 3):
            table.add(np.random.default_rng(seed))
        got: dict[int, list[np.ndarray]] = {s: [] for s in range(3)}
        for k in range(40):
            # Mixed use: all streams together, then a subset, then all again.
            slots = None if k % 3 else np.array([2, 0])
            out = table.take(slots)
            for s, sample in zip([0, 1, 2] if slots is None else [2, 0], out, strict=True):
                got[s].append(sample)
        for s, seed in enumerate((1, 2, 3)):
            assert np.array_equal(np.array(got[s]), one_by_one(seed, len(got[s])))
    feed, rng = UniformFeed(np.random.default_rng(9), block=5), np.random.default_rng(9)
    assert [feed.next() for _ in range(23)] == [rng.random() for _ in range(23)]
    with pytest.raises(ValueError, match="kind"):
        BlockDraws(3, "poisson")


def test_body_vector_form_is_the_rotation_transpose():
    v = np.array([0.19, 0.003, 0.45])
    form = body_vector_form(v)
    rng = np.random.default_rng(4)
    q = rng.normal(size=(50, 4))
    got = (q[:, :, None] * q[:, None, :]).reshape(-1, 16) @ form / (q * q).sum(axis=1)[:, None]
    want = np.array([quat_to_rotmat(quat_normalize(x)).T @ v for x in q])
    assert np.abs(got - want).max() < 1e-15
