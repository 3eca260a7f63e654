"""Sonar geometry, range limits, dropouts and spikes; magnetometer field direction; battery sag
and depletion; encoder quantisation; the SensorSuite's rates, latency, seeding and input checks."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import quat_from_euler, quat_to_rotmat
from sitl.sensors import (
    BatteryConfig,
    BatteryModel,
    EarthFieldConfig,
    ImuConfig,
    MagConfig,
    MagModel,
    RotorEncoderConfig,
    RotorEncoderModel,
    SensorConfig,
    SensorSuite,
    SonarConfig,
    SonarModel,
    TriadNoiseConfig,
    VibrationConfig,
)
from sitl.truth import TruthState

pytestmark = pytest.mark.unit

QUIET_SONAR = SonarConfig(sigma_base_m=0.0, sigma_range_frac=0.0, dropout_prob=0.0, spike_prob=0.0)
HOVER_RADPS = (211.5, 230.4)


def truth(
    t_us: int = 0,
    height_m: float = 1.0,
    roll: float = 0.0,
    pitch: float = 0.0,
    yaw: float = 0.0,
    power_w: float = 0.0,
    rotors: tuple[float, float] = HOVER_RADPS,
) -> TruthState:
    return TruthState(
        t_us=t_us,
        pos_ned_m=np.array([0.3, -0.2, -height_m]),
        vel_ned_mps=np.zeros(3),
        q_ned_frd=quat_from_euler(roll, pitch, yaw),
        omega_frd_radps=np.zeros(3),
        accel_frd_mps2=np.array([0.0, 0.0, -STANDARD_GRAVITY_MPS2]),
        rotor_speed_radps=rotors,
        on_ground=False,
        power_w=power_w,
    )


def sonar_reading(config: SonarConfig, t: TruthState, seed: int = 0) -> float | None:
    model = SonarModel(config, np.random.default_rng(seed))
    return model.sample(t.pos_ned_m, quat_to_rotmat(t.q_ned_frd), t.rotor_speed_radps)


# --- sonar -------------------------------------------------------------------------------------


@pytest.mark.parametrize(("roll_deg", "pitch_deg"), [(0, 0), (20, 0), (0, -15), (12, 18)])
def test_sonar_slant_range_is_height_over_cos_roll_cos_pitch(roll_deg, pitch_deg):
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    got = sonar_reading(QUIET_SONAR, truth(height_m=2.0, roll=r, pitch=p, yaw=1.0))
    assert got == pytest.approx(2.0 / (math.cos(r) * math.cos(p)), abs=1e-9)


def test_sonar_mount_offset_below_the_cg_shortens_the_range():
    cfg = replace(QUIET_SONAR, mount_frd_m=(0.0, 0.0, 0.05))
    assert sonar_reading(cfg, truth(height_m=1.0)) == pytest.approx(0.95, abs=1e-9)


def test_sonar_no_echo_beyond_the_beam_tilt_limit():
    t = truth(height_m=1.0, roll=math.radians(QUIET_SONAR.max_tilt_deg + 1.0))
    assert sonar_reading(QUIET_SONAR, t) is None
    t = truth(height_m=1.0, roll=math.radians(QUIET_SONAR.max_tilt_deg - 1.0))
    assert sonar_reading(QUIET_SONAR, t) is not None


def test_sonar_beyond_max_range_no_echo_or_max_range_return():
    far = truth(height_m=6.5)
    assert sonar_reading(QUIET_SONAR, far) is None
    cfg = replace(QUIET_SONAR, beyond_max="max_range")
    assert sonar_reading(cfg, far) == 6.0
    assert sonar_reading(QUIET_SONAR, truth(height_m=5.9)) == pytest.approx(5.9)


def test_sonar_below_min_range_reads_min_range():
    assert sonar_reading(QUIET_SONAR, truth(height_m=0.01)) == pytest.approx(0.03)


def test_sonar_dropout_fraction_matches_setting():
    cfg = replace(QUIET_SONAR, dropout_prob=0.2)
    model = SonarModel(cfg, np.random.default_rng(5))
    t = truth(height_m=1.5)
    R = quat_to_rotmat(t.q_ned_frd)
    n = 20_000
    missed = sum(model.sample(t.pos_ned_m, R, HOVER_RADPS) is None for _ in range(n))
    # Binomial standard deviation is 0.0028: 0.01 is more than 3.5 sigma.
    assert missed / n == pytest.approx(0.2, abs=0.01)


def test_sonar_noise_grows_with_range():
    cfg = replace(QUIET_SONAR, sigma_base_m=0.01, sigma_range_frac=0.01)
    model = SonarModel(cfg, np.random.default_rng(6))
    for height in (0.5, 3.0):
        t = truth(height_m=height)
        R = quat_to_rotmat(t.q_ned_frd)
        r = np.array([model.sample(t.pos_ned_m, R, HOVER_RADPS) for _ in range(10_000)])
        assert np.mean(r) == pytest.approx(height, abs=0.003)
        assert np.std(r) == pytest.approx(0.01 + 0.01 * height, rel=0.05)


def test_rotor_wash_spikes_read_short_only_while_rotors_turn():
    cfg = replace(QUIET_SONAR, spike_prob=0.1)
    t = truth(height_m=2.0)
    R = quat_to_rotmat(t.q_ned_frd)
    for rotors, expected in ((HOVER_RADPS, 0.1), ((0.0, 0.0), 0.0)):
        model = SonarModel(cfg, np.random.default_rng(7))
        r = np.array([model.sample(t.pos_ned_m, R, rotors) for _ in range(10_000)])
        assert np.all(r <= 2.0 + 1e-12)
        assert np.mean(r < 2.0 - 1e-9) == pytest.approx(expected, abs=0.01)


# --- magnetometer ------------------------------------------------------------------------------

CLEAN_MAG = MagConfig(
    noise_sigma_gauss=0.0,
    hard_iron_gauss=(0.0, 0.0, 0.0),
    current_coeff_gauss_per_a=(0.0, 0.0, 0.0),
    resolution_gauss=0.0,
)


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -120.0])
def test_mag_field_direction_matches_the_configured_location(yaw_deg):
    earth = EarthFieldConfig(declination_deg=-4.0, inclination_deg=60.0, strength_gauss=0.5)
    model = MagModel(replace(CLEAN_MAG, earth=earth), np.random.default_rng(0))
    b = model.sample(quat_to_rotmat(quat_from_euler(0.0, 0.0, math.radians(yaw_deg))), 0.0)
    assert np.linalg.norm(b) == pytest.approx(0.5, rel=1e-9)
    # Level: heading from the horizontal components is declination minus yaw.
    heading_deg = math.degrees(math.atan2(b[1], b[0]))
    assert heading_deg == pytest.approx(-4.0 - yaw_deg, abs=1e-9)
    assert math.degrees(math.atan2(b[2], math.hypot(b[0], b[1]))) == pytest.approx(60.0)


def test_default_location_field_points_north_and_down():
    b = EarthFieldConfig().field_ned_gauss()
    assert b[0] > 0.0 and b[2] > 2.0 * b[0]  # northern hemisphere, inclination above 60 deg
    assert np.linalg.norm(b) == pytest.approx(0.49, rel=1e-9)


def test_mag_hard_iron_soft_iron_and_motor_current():
    cfg = replace(
        CLEAN_MAG,
        hard_iron_gauss=(0.01, -0.02, 0.03),
        soft_iron=((1.1, 0.0, 0.0), (0.0, 0.9, 0.0), (0.0, 0.0, 1.0)),
        current_coeff_gauss_per_a=(0.0, 0.001, 0.004),
    )
    model = MagModel(cfg, np.random.default_rng(0))
    R = quat_to_rotmat(quat_from_euler(0.1, -0.2, 0.7))
    ideal = model.ideal_frd_gauss(R)
    got = model.sample(R, current_a=5.0)
    expected = np.diag([1.1, 0.9, 1.0]) @ ideal + [0.01, -0.02, 0.03] + np.array([0, 0.005, 0.02])
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_mag_noise_and_quantisation():
    model = MagModel(replace(CLEAN_MAG, noise_sigma_gauss=0.003, resolution_gauss=0.00092),
                     np.random.default_rng(1))  # fmt: skip
    R = np.eye(3)
    b = np.array([model.sample(R, 0.0) for _ in range(5000)])
    steps = b / 0.00092
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.std(b[:, 0]) == pytest.approx(math.sqrt(0.003**2 + 0.00092**2 / 12), rel=0.05)


def test_bad_earth_field_names_the_field():
    with pytest.raises(ValueError, match="inclination_deg"):
        EarthFieldConfig(inclination_deg=95.0)
    with pytest.raises(ValueError, match="soft_iron"):
        MagConfig(soft_iron=((1, 0, 0), (0, 1, 0)))


# --- battery and encoders ----------------------------------------------------------------------


def test_battery_sags_under_load_by_the_internal_resistance():
    cfg = BatteryConfig(avionics_power_w=0.0)
    idle = BatteryModel(cfg, np.random.default_rng(0))
    idle.step(0.0, 0.01)
    loaded = BatteryModel(cfg, np.random.default_rng(0))
    loaded.step(36.0, 0.01)
    assert idle.voltage_v == pytest.approx(8.4)
    assert loaded.voltage_v == pytest.approx(8.4 - loaded.current_a * 0.05, abs=1e-12)
    assert loaded.current_a * loaded.voltage_v == pytest.approx(36.0)  # current = P / V
    assert 8.1 < loaded.voltage_v < 8.3


def test_battery_depletes_in_15_to_17_minutes_of_hover():
    battery = BatteryModel(BatteryConfig(), np.random.default_rng(0))
    dt_s, t_s = 0.1, 0.0
    half_v = None
    while not battery.depleted:
        battery.step(36.0, dt_s)
        t_s += dt_s
        if half_v is None and battery.soc <= 0.5:
            half_v = battery.voltage_v
    assert 15 * 60 <= t_s <= 17 * 60
    assert battery.charge_used_ah == pytest.approx(1.35, rel=1e-3)
    assert 8.3 > half_v > battery.voltage_v  # the voltage falls as the charge is used


def test_battery_beyond_its_maximum_power_gives_the_maximum():
    battery = BatteryModel(BatteryConfig(), np.random.default_rng(0))
    battery.step(1e4, 0.01)  # far above V^2 / 4R = 353 W
    assert battery.voltage_v == pytest.approx(4.2)


def test_encoders_are_quantised_and_unbiased():
    model = RotorEncoderModel(RotorEncoderConfig(resolution_radps=2.0, noise_sigma_radps=0.7),
                              np.random.default_rng(3))  # fmt: skip
    r = np.array([model.sample((200.3, 215.9)) for _ in range(4000)])
    np.testing.assert_allclose(r / 2.0, np.round(r / 2.0))
    np.testing.assert_allclose(r.mean(axis=0), [200.3, 215.9], atol=0.05)


# --- the suite ---------------------------------------------------------------------------------


def run_suite(suite: SensorSuite, seconds: float, **truth_kw) -> list:
    dt_us = round(1e6 / suite.frame_hz)
    n = round(seconds * suite.frame_hz)
    return [suite.sample(truth(t_us=k * dt_us, **truth_kw), k) for k in range(n)]


def test_suite_sensor_rates_over_two_seconds():
    cfg = SensorConfig.preset("mpu6000")
    cfg = replace(cfg, sonar=replace(cfg.sonar, dropout_prob=0.0), battery=replace(
        cfg.battery, rate_hz=10.0))  # fmt: skip
    frames = run_suite(SensorSuite(cfg, seed=1, frame_hz=200.0), 2.0, height_m=1.0)
    assert len(frames) == 400
    assert sum(f.mag_frd_gauss is not None for f in frames) == 200  # 100 Hz
    assert sum(f.sonar_range_m is not None for f in frames) == 25  # 12.5 Hz
    assert sum(not math.isnan(f.battery_voltage_v) for f in frames) == 20  # 10 Hz
    assert all(f.t_us == k * 5000 and f.frame == k for k, f in enumerate(frames))


def test_suite_non_divisor_rate_keeps_its_mean():
    cfg = SensorConfig()
    cfg = replace(cfg, sonar=replace(cfg.sonar, rate_hz=15.0, dropout_prob=0.0))
    frames = run_suite(SensorSuite(cfg, seed=1, frame_hz=200.0), 4.0)
    due = [k for k, f in enumerate(frames) if f.sonar_range_m is not None]
    assert len(due) == 60
    assert set(np.diff(due)) <= {13, 14}  # 200 / 15 = 13.3 frames


def test_suite_memsense_gyro_noise_per_sample():
    suite = SensorSuite(SensorConfig.preset("memsense"), seed=2, frame_hz=100.0)
    frames = run_suite(suite, 30.0)
    g = np.array([f.gyro_frd_radps for f in frames])
    expected = suite.config.imu.gyro.noise_density * math.sqrt(100.0)
    assert np.std(g - g.mean(axis=0), axis=0) == pytest.approx([expected] * 3, rel=0.1)


def test_suite_mag_latency_delays_the_reading_exactly():
    cfg = replace(SensorConfig(), mag=replace(CLEAN_MAG, latency_s=0.02))
    suite = SensorSuite(cfg, seed=1, frame_hz=200.0)
    readings = []
    for k in range(40):
        yaw = 0.0 if k < 20 else math.radians(90.0)  # a step turn at frame 20
        readings.append(suite.sample(truth(t_us=k * 5000, yaw=yaw), k).mag_frd_gauss)
    heading = [math.degrees(math.atan2(b[1], b[0])) for b in readings if b is not None]
    changed = [k for k, b in enumerate(readings) if b is not None and abs(
        math.degrees(math.atan2(b[1], b[0])) - heading[0]) > 45.0]  # fmt: skip
    assert changed[0] == 24  # 20 ms = 4 frames after the turn


def test_suite_same_seed_same_frames_other_seed_other_frames():
    a = run_suite(SensorSuite(SensorConfig(), seed=9, frame_hz=200.0), 0.5)
    b = run_suite(SensorSuite(SensorConfig(), seed=9, frame_hz=200.0), 0.5)
    c = run_suite(SensorSuite(SensorConfig(), seed=10, frame_hz=200.0), 0.5)
    assert all(
        np.array_equal(x.gyro_frd_radps, y.gyro_frd_radps) for x, y in zip(a, b, strict=True)
    )
    assert not np.array_equal(a[3].gyro_frd_radps, c[3].gyro_frd_radps)


def test_suite_one_sensor_config_leaves_the_others_noise_alone():
    base = SensorConfig()
    other = replace(base, sonar=replace(base.sonar, dropout_prob=0.5))
    a = run_suite(SensorSuite(base, seed=4, frame_hz=200.0), 0.3)
    b = run_suite(SensorSuite(other, seed=4, frame_hz=200.0), 0.3)
    assert all(
        np.array_equal(x.gyro_frd_radps, y.gyro_frd_radps) for x, y in zip(a, b, strict=True)
    )


def test_suite_bad_config_names_the_field():
    with pytest.raises(ValueError, match="max_range_m"):
        SensorConfig(sonar=SonarConfig(max_range_m=-1.0))
    with pytest.raises(ValueError, match="dropout_prob"):
        SonarConfig(dropout_prob=1.5)
    with pytest.raises(ValueError, match="capacity_ah"):
        BatteryConfig(capacity_ah=0.0)
    with pytest.raises(ValueError, match=r"mag\.rate_hz"):
        SensorSuite(SensorConfig(), seed=0, frame_hz=50.0)
    with pytest.raises(ValueError, match="preset"):
        SensorConfig.preset("bmi088")


def test_suite_bad_input_changes_nothing():
    clean = SensorSuite(SensorConfig(), seed=3, frame_hz=200.0)
    tried = SensorSuite(SensorConfig(), seed=3, frame_hz=200.0)
    bad = replace(truth(), pos_ned_m=np.array([0.0, np.nan, -1.0]))
    with pytest.raises(ValueError, match="pos_ned_m"):
        tried.sample(bad, 0)
    with pytest.raises(ValueError, match="quaternion"):
        tried.sample(replace(truth(), q_ned_frd=np.zeros(4)), 0)
    a, b = clean.sample(truth(), 0), tried.sample(truth(), 0)
    assert np.array_equal(a.gyro_frd_radps, b.gyro_frd_radps)
    assert a.battery_voltage_v == b.battery_voltage_v
    with pytest.raises(ValueError, match="does not follow"):
        tried.sample(truth(t_us=5000), 0)
    with pytest.raises(ValueError, match="does not follow"):
        tried.sample(truth(t_us=0), 1)


def test_suite_battery_current_shows_in_the_magnetometer():
    cfg = replace(SensorConfig(), mag=replace(CLEAN_MAG, current_coeff_gauss_per_a=(0, 0, 0.01)))
    idle = SensorSuite(cfg, seed=1, frame_hz=200.0).sample(truth(power_w=0.0), 0)
    hover = SensorSuite(cfg, seed=1, frame_hz=200.0).sample(truth(power_w=36.0), 0)
    dz = hover.mag_frd_gauss[2] - idle.mag_frd_gauss[2]
    assert dz == pytest.approx(0.01 * (hover.battery_current_a - idle.battery_current_a), abs=1e-3)
    assert dz > 0.04  # about 4.7 A more


def test_config_from_a_scenario_table():
    cfg = SensorConfig.from_mapping(
        {
            "preset": "memsense",
            "sonar": {"dropout_prob": 0.1, "mount_frd_m": [0.0, 0.0, 0.04]},
            "mag": {
                "earth": {"declination_deg": 2.5},
                "soft_iron": [[1.02, 0, 0], [0, 0.98, 0], [0, 0, 1]],
            },
        }
    )
    assert cfg.imu == SensorConfig.preset("memsense").imu
    assert cfg.sonar.dropout_prob == 0.1 and cfg.sonar.mount_frd_m == (0.0, 0.0, 0.04)
    assert cfg.mag.earth.declination_deg == 2.5
    assert cfg.mag.earth.inclination_deg == EarthFieldConfig().inclination_deg
    assert cfg.mag.soft_iron[0] == (1.02, 0, 0)
    assert SensorConfig.from_mapping({}) == SensorConfig.preset("mpu6000")


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"sonar": {"dropout_proba": 0.1}}, r"sonar\.dropout_proba: unknown field"),
        ({"mag": {"earth": {"inclination_deg": 120.0}}}, r"mag\.earth: .*inclination_deg"),
        ({"battery": {"capacity_ah": -1}}, r"battery: .*capacity_ah"),
        ({"preset": "adis"}, "unknown sensor preset"),
        ({"imu": 3}, "imu"),
    ],
)
def test_config_from_a_bad_table_names_the_field(table, message):
    with pytest.raises(ValueError, match=message):
        SensorConfig.from_mapping(table)


def test_rotor_vibration_shows_at_the_rotor_frequency_and_stops_with_the_rotors():
    quiet = TriadNoiseConfig(noise_density=0.0, random_walk=0.0, turn_on_bias_max=0.0,
                             saturation=1e3)  # fmt: skip
    vib = VibrationConfig(accel_mps2=1.0, ref_rotor_speed_radps=220.0, direction_frd=(0, 0, 1))
    cfg = replace(SensorConfig(), imu=ImuConfig(gyro=quiet, accel=quiet, vibration=vib))
    frame_hz = 200.0
    # Rotors at different speeds, so their sum's mean square is the sum of theirs whatever the
    # phases: amplitude (omega / 220)^2 each, mean square half the amplitude squared.
    for rotors in ((200.0, 240.0), (110.0, 0.0)):
        expected_rms = math.sqrt(sum((w / 220.0) ** 4 for w in rotors) / 2.0)
        frames = run_suite(SensorSuite(cfg, seed=1, frame_hz=frame_hz), 10.0, rotors=rotors)
        shake = np.array([f.accel_frd_mps2 for f in frames]) - [0.0, 0.0, -STANDARD_GRAVITY_MPS2]
        np.testing.assert_allclose(shake[:, :2], 0.0, atol=1e-12)
        assert np.sqrt(np.mean(shake[:, 2] ** 2)) == pytest.approx(expected_rms, rel=0.05)
        spectrum = np.abs(np.fft.rfft(shake[:, 2]))
        peak_hz = np.fft.rfftfreq(len(shake), 1.0 / frame_hz)[np.argmax(spectrum)]
        assert peak_hz == pytest.approx(max(rotors) / (2 * math.pi), abs=0.1)
    still = run_suite(SensorSuite(cfg, seed=1, frame_hz=frame_hz), 1.0, rotors=(0.0, 0.0))
    assert all(np.array_equal(f.accel_frd_mps2, [0.0, 0.0, -STANDARD_GRAVITY_MPS2]) for f in still)


def test_vibration_off_by_default_leaves_the_noise_unchanged():
    assert not SensorConfig().imu.vibration.enabled
    with pytest.raises(ValueError, match="direction_frd"):
        VibrationConfig(direction_frd=(0.0, 0.0, 0.0))
