"""The navigation filter on synthetic flights: a known trajectory integrated finely (1 kHz), sampled
into noisy IMU / mocap / sonar / magnetometer readings at their own rates, fed to the filter at
100 Hz; judged in SI units against the truth on simulated time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
from autopilot.estimation.process_model import GRAVITY_NED_MPS2
from autopilot.params import ParamRegistry
from flightcore.rotation import (
    quat_conjugate,
    quat_from_euler,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_rotmat,
    rotvec_from_quat,
)

pytestmark = pytest.mark.unit

IMU_DT_US = 10_000  # 100 Hz, as the SITL HAL
SUBSTEPS = 10  # truth integrated at 1 kHz
MAG_REF_NED_GAUSS = np.array([0.21, 0.01, 0.42])
GYRO_BIAS_RADPS = np.deg2rad([10.0, -7.0, 10.0])
MOCAP_LATENCY_US = 7_000


@dataclass
class Sensors:
    """Noise figures (1-sigma per sample) and biases of the synthetic sensors."""

    gyro_sigma_radps: float = 8.7e-5 * np.sqrt(100.0)  # MPU density at 100 Hz
    accel_sigma_mps2: float = 3.9e-3 * np.sqrt(100.0)
    gyro_bias_radps: np.ndarray | None = None
    accel_bias_mps2: np.ndarray | None = None
    mocap_pos_sigma_m: float = 1e-3
    mocap_yaw_sigma_rad: float = 2e-3
    mag_sigma_gauss: float = 3e-3
    sonar_sigma_m: float = 0.015
    sonar_scale_sigma: float = 0.01


@dataclass
class Truth:
    t_us: np.ndarray  # (K,)
    pos: np.ndarray  # (K, 3)
    vel: np.ndarray
    q: np.ndarray  # (K, 4)
    gyro: np.ndarray  # true body rates at the sample (K, 3)
    accel: np.ndarray  # true specific force at the sample (K, 3)


def make_truth(duration_s: float, manoeuvre: bool, still_s: float = 1.5) -> Truth:
    """A still start (for alignment) at p0, then either a gentle hover (small sway) or a
    manoeuvre: +-12 deg roll/pitch oscillations, a 0.6 rad/s yaw turn, and a horizontal
    acceleration of 1.2 m/s^2 amplitude with vertical 0.5 m/s^2. Body rates and NED acceleration
    are smooth functions of time; attitude, velocity and position are integrated at 1 kHz."""
    p = np.array([1.0, -2.0, -1.5])
    v = np.zeros(3)
    q = quat_from_euler(0.02, -0.03, 0.7)
    n = int(duration_s * 1e6 / IMU_DT_US)
    dt = IMU_DT_US * 1e-6 / SUBSTEPS

    def rates(t: float) -> np.ndarray:
        if t < still_s:
            return np.zeros(3)
        s = t - still_s
        ramp = min(s / 1.0, 1.0)
        if manoeuvre:
            return ramp * np.array(
                [0.6 * np.sin(2.8 * s), 0.5 * np.sin(2.2 * s + 0.4), 0.6 * np.cos(0.3 * s)]
            )
        return ramp * np.array([0.03 * np.sin(1.1 * s), 0.03 * np.sin(0.9 * s), 0.02])

    def accel_ned(t: float) -> np.ndarray:
        if t < still_s:
            return np.zeros(3)
        s = t - still_s
        ramp = min(s / 1.0, 1.0)
        if manoeuvre:
            return ramp * np.array(
                [1.2 * np.cos(0.9 * s), 1.0 * np.cos(0.7 * s), 0.5 * np.cos(1.3 * s)]
            )
        return ramp * np.array(
            [0.05 * np.cos(0.8 * s), 0.05 * np.cos(0.6 * s), 0.02 * np.cos(0.5 * s)]
        )

    out = {k: np.empty((n, d)) for k, d in (("p", 3), ("v", 3), ("q", 4), ("w", 3), ("f", 3))}
    for k in range(n):
        t = k * IMU_DT_US * 1e-6
        a = accel_ned(t)
        out["p"][k], out["v"][k], out["q"][k] = p, v, q
        out["w"][k] = rates(t)
        out["f"][k] = quat_to_rotmat(q).T @ (a - GRAVITY_NED_MPS2)
        for j in range(SUBSTEPS):
            tj = t + j * dt
            a = accel_ned(tj + 0.5 * dt)
            p = p + v * dt + 0.5 * a * dt**2
            v = v + a * dt
            q = quat_normalize(quat_multiply(q, quat_from_rotvec(rates(tj + 0.5 * dt) * dt)))
    t_us = np.arange(n, dtype=np.int64) * IMU_DT_US + 1_000_000
    return Truth(t_us, out["p"], out["v"], out["q"], out["w"], out["f"])


def attitude_error_rad(q_est: np.ndarray, q_true: np.ndarray) -> float:
    return float(np.linalg.norm(rotvec_from_quat(quat_multiply(quat_conjugate(q_true), q_est))))


def fly(
    truth: Truth,
    sensors: Sensors,
    seed: int,
    nav_filter: NavigationFilter | None = None,
    outlier_every: int = 0,
    with_mag: bool = True,
    with_mocap: bool = True,
    stamp_arrival: bool = False,
) -> tuple[NavigationFilter, list, dict]:
    """Feed the sensors to a filter; returns the filter, the NavStates after each IMU step and
    counts of what was fused."""
    rng = np.random.default_rng(seed)
    registry = ParamRegistry(ESTIMATION_PARAMS)
    nf = nav_filter or NavigationFilter(registry)
    gb = np.zeros(3) if sensors.gyro_bias_radps is None else sensors.gyro_bias_radps
    ab = np.zeros(3) if sensors.accel_bias_mps2 is None else sensors.accel_bias_mps2
    # Mocap reports the pose of 7 ms ago: interpolate the truth between samples.
    lag_steps, lag_frac = divmod(MOCAP_LATENCY_US, IMU_DT_US)
    w_old = lag_frac / IMU_DT_US
    counts = {"mocap": 0, "mag": 0, "sonar": 0, "outliers": 0}
    states = []
    for k, t_us in enumerate(truth.t_us):
        gyro = truth.gyro[k] + gb + rng.normal(0.0, sensors.gyro_sigma_radps, 3)
        accel = truth.accel[k] + ab + rng.normal(0.0, sensors.accel_sigma_mps2, 3)
        nf.predict(int(t_us), gyro, accel)
        if with_mocap:
            k1 = max(k - lag_steps, 0)
            k0 = max(k1 - 1, 0)
            pos = (1.0 - w_old) * truth.pos[k1] + w_old * truth.pos[k0]
            step = rotvec_from_quat(quat_multiply(quat_conjugate(truth.q[k0]), truth.q[k1]))
            q_true = quat_multiply(truth.q[k0], quat_from_rotvec((1.0 - w_old) * step))
            pos = pos + rng.normal(0.0, sensors.mocap_pos_sigma_m, 3)
            if outlier_every and k > 400 and k % outlier_every == 0:
                # 20 sigma of the filter's own mocap noise, in a random direction.
                direction = rng.normal(size=3)
                pos = pos + 20.0 * 3e-3 * direction / np.linalg.norm(direction)
                counts["outliers"] += 1
            dq = quat_from_rotvec(
                np.array([0.0, 0.0, rng.normal(0.0, sensors.mocap_yaw_sigma_rad)])
            )
            q_meas = quat_multiply(dq, q_true)
            # Stamped with its capture time, as the runtime passes it, or with its arrival.
            stamp = int(t_us) if stamp_arrival else int(t_us) - MOCAP_LATENCY_US
            counts["mocap"] += nf.update_mocap(stamp, pos, q_meas)
        if with_mag and k % 2 == 0:
            mag = quat_to_rotmat(truth.q[k]).T @ MAG_REF_NED_GAUSS
            counts["mag"] += nf.update_mag(
                int(t_us), mag + rng.normal(0.0, sensors.mag_sigma_gauss, 3)
            )
        if k % 8 == 0:
            r_true = -truth.pos[k][2] / quat_to_rotmat(truth.q[k])[2, 2]
            sigma = sensors.sonar_sigma_m + sensors.sonar_scale_sigma * r_true
            counts["sonar"] += nf.update_sonar(int(t_us), r_true + rng.normal(0.0, sigma))
        states.append(nf.nav_state())
    return nf, states, counts


def steady_errors(truth: Truth, states: list, from_s: float) -> dict[str, float]:
    k0 = int(from_s * 1e6 / IMU_DT_US)
    pos = [np.linalg.norm(s.pos_ned_m - truth.pos[k]) for k, s in enumerate(states) if k >= k0]
    att = [attitude_error_rad(s.q_ned_frd, truth.q[k]) for k, s in enumerate(states) if k >= k0]
    vel = [np.linalg.norm(s.vel_ned_mps - truth.vel[k]) for k, s in enumerate(states) if k >= k0]
    return {
        "pos_max_m": float(np.max(pos)),
        "att_max_deg": float(np.rad2deg(np.max(att))),
        "vel_max_mps": float(np.max(vel)),
    }


@pytest.fixture(scope="module")
def hover_truth() -> Truth:
    return make_truth(12.0, manoeuvre=False)


@pytest.fixture(scope="module")
def manoeuvre_truth() -> Truth:
    return make_truth(14.0, manoeuvre=True)


def test_hover_converges_with_10_deg_s_gyro_bias(hover_truth: Truth) -> None:
    sensors = Sensors(
        gyro_bias_radps=GYRO_BIAS_RADPS, accel_bias_mps2=np.array([0.03, -0.02, 0.05])
    )
    nf, states, counts = fly(hover_truth, sensors, seed=1)
    assert nf.aligned
    # Alignment after 1 s of still samples: the first ~100 steps only average.
    assert counts["mocap"] > 1000 and counts["sonar"] > 100
    assert counts["mag"] == 0  # one yaw source at a time: mocap
    err = steady_errors(hover_truth, states, from_s=8.0)
    assert err["pos_max_m"] < 0.02, err
    assert err["att_max_deg"] < 1.0, err
    final = states[-1]
    bias_err_degps = np.rad2deg(np.abs(final.gyro_bias_radps - GYRO_BIAS_RADPS))
    assert np.all(bias_err_degps < 0.5), bias_err_degps
    assert final.health.converged and final.health.healthy
    assert final.health.mocap_age_s < 0.02
    assert final.health.mocap_rejected == 0


def test_manoeuvre_tracks_attitude_position_and_biases(manoeuvre_truth: Truth) -> None:
    accel_bias = np.array([0.25, -0.2, 0.15])
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS, accel_bias_mps2=accel_bias)
    _nf, states, _counts = fly(manoeuvre_truth, sensors, seed=2)
    err = steady_errors(manoeuvre_truth, states, from_s=8.0)
    assert err["pos_max_m"] < 0.02, err
    assert err["att_max_deg"] < 1.0, err
    assert err["vel_max_mps"] < 0.1, err
    final = states[-1]
    assert np.all(np.rad2deg(np.abs(final.gyro_bias_radps - GYRO_BIAS_RADPS)) < 0.5)
    # Rotating through yaw makes the horizontal accel biases observable apart from tilt.
    assert np.all(np.abs(final.accel_bias_mps2 - accel_bias) < 0.08), final.accel_bias_mps2
    assert final.health.mocap_rejected == 0


def test_noisier_memsense_gyro_still_meets_bounds_in_manoeuvre(manoeuvre_truth: Truth) -> None:
    # The paper's IMU: 0.45 deg/s 1-sigma at 50 Hz bandwidth -> density 0.45/sqrt(50) deg/s/rtHz.
    # Judged on the manoeuvre: in a still hover tilt and horizontal accel bias are separable only
    # through yaw rotation, and with this gyro the filter's own tilt 1-sigma there is ~1.1 deg.
    sigma = np.deg2rad(0.45) / np.sqrt(50.0) * np.sqrt(100.0)
    sensors = Sensors(gyro_sigma_radps=sigma, gyro_bias_radps=GYRO_BIAS_RADPS)
    _, states, _ = fly(manoeuvre_truth, sensors, seed=3)
    err = steady_errors(manoeuvre_truth, states, from_s=8.0)
    assert err["pos_max_m"] < 0.02 and err["att_max_deg"] < 1.0, err


def test_outliers_of_20_sigma_are_rejected_and_counted(hover_truth: Truth) -> None:
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    _nf, states, counts = fly(hover_truth, sensors, seed=4, outlier_every=37)
    health = states[-1].health
    assert counts["outliers"] > 10
    assert health.mocap_rejected == counts["outliers"]
    err = steady_errors(hover_truth, states, from_s=8.0)
    assert err["pos_max_m"] < 0.02, err


def test_sonar_outlier_rejected_and_counted(hover_truth: Truth) -> None:
    nf, _, _ = fly(hover_truth, Sensors(), seed=5)
    before = nf.nav_state()
    # 20 sigma of the filter's sonar noise above the true slant range.
    sigma = 0.02 + 0.01 * 1.5
    assert nf.update_sonar(nf.t_us, 1.5 + 20 * sigma) is False
    after = nf.nav_state()
    assert after.health.sonar_rejected == before.health.sonar_rejected + 1
    assert after.health.sonar_ratio > 1.0
    np.testing.assert_array_equal(after.pos_ned_m, before.pos_ned_m)


def test_covariance_stays_symmetric_positive_definite_through_several_updates(
    manoeuvre_truth: Truth,
) -> None:
    rng = np.random.default_rng(6)
    nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS))
    for k, t_us in enumerate(manoeuvre_truth.t_us[:900]):
        nf.predict(int(t_us), manoeuvre_truth.gyro[k], manoeuvre_truth.accel[k])
        # Several updates between two predictions: mocap twice, mag, sonar.
        for _ in range(2):
            nf.update_mocap(
                int(t_us), manoeuvre_truth.pos[k] + rng.normal(0, 1e-3, 3), manoeuvre_truth.q[k]
            )
        mag = quat_to_rotmat(manoeuvre_truth.q[k]).T @ MAG_REF_NED_GAUSS
        nf.update_mag(int(t_us), mag)
        r = -manoeuvre_truth.pos[k][2] / quat_to_rotmat(manoeuvre_truth.q[k])[2, 2]
        nf.update_sonar(int(t_us), r)
        if nf.aligned:
            p = nf.covariance
            np.testing.assert_allclose(p, p.T, atol=0.0)
            assert np.linalg.eigvalsh(p).min() > 0.0


def test_mag_alone_aligns_yaw_and_holds_attitude(manoeuvre_truth: Truth) -> None:
    # No mocap: yaw from the magnetometer at alignment and after. Position is then unobservable;
    # attitude must still hold within a few degrees (gyro bias converges from gravity and mag).
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    nf, states, counts = fly(manoeuvre_truth, sensors, seed=7, with_mocap=False)
    assert nf.aligned and counts["mag"] > 500
    err = steady_errors(manoeuvre_truth, states, from_s=10.0)
    assert err["att_max_deg"] < 5.0, err
    assert not states[-1].health.healthy  # no mocap: not fit for position flight


def test_bad_input_is_refused_and_changes_nothing(hover_truth: Truth) -> None:
    nf, _, _ = fly(hover_truth, Sensors(), seed=8)
    x, p, t = nf.state, nf.covariance, nf.t_us
    with pytest.raises(ValueError):
        nf.predict(t, np.zeros(3), -GRAVITY_NED_MPS2)  # time not advancing
    with pytest.raises(ValueError):
        nf.predict(t + 10_000, np.array([0.0, np.nan, 0.0]), -GRAVITY_NED_MPS2)
    with pytest.raises(ValueError):
        nf.update_mocap(t, np.zeros(2), np.array([1.0, 0, 0, 0]))
    with pytest.raises(ValueError):
        nf.update_mocap(t, np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError):
        nf.update_mag(t + 1_000_000, MAG_REF_NED_GAUSS)  # from the future
    with pytest.raises(ValueError):
        nf.update_sonar(t, float("inf"))
    np.testing.assert_array_equal(nf.state, x)
    np.testing.assert_array_equal(nf.covariance, p)
    assert nf.t_us == t


def test_batch_filter_agrees_with_filterpy_reference(manoeuvre_truth: Truth) -> None:
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    n = 300
    short = Truth(
        *(getattr(manoeuvre_truth, f)[:n] for f in ("t_us", "pos", "vel", "q", "gyro", "accel"))
    )
    fast, fast_states, _ = fly(short, sensors, seed=9)
    ref_filter = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), reference=True)
    ref, ref_states, _ = fly(short, sensors, seed=9, nav_filter=ref_filter)
    np.testing.assert_allclose(fast.state, ref.state, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.covariance, ref.covariance, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(fast_states[-1].q_ned_frd, ref_states[-1].q_ned_frd, atol=1e-12)


def test_arrival_stamped_mocap_needs_the_delay_parameter(manoeuvre_truth: Truth) -> None:
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    registry = ParamRegistry(ESTIMATION_PARAMS)
    registry.set("EKF_MOC_DELAY", MOCAP_LATENCY_US * 1e-6)
    _, states, _ = fly(
        manoeuvre_truth, sensors, seed=11, nav_filter=NavigationFilter(registry), stamp_arrival=True
    )
    err = steady_errors(manoeuvre_truth, states, from_s=8.0)
    assert err["pos_max_m"] < 0.02 and err["att_max_deg"] < 1.0, err
    # Without it, the 7 ms lag at ~1 m/s shows as a position bias of several millimetres.
    _, naive, _ = fly(manoeuvre_truth, sensors, seed=11, stamp_arrival=True)
    assert steady_errors(manoeuvre_truth, naive, from_s=8.0)["pos_max_m"] > err["pos_max_m"]


def test_parameter_change_takes_effect_through_revision(hover_truth: Truth) -> None:
    registry = ParamRegistry(ESTIMATION_PARAMS)
    nf = NavigationFilter(registry)
    # Claiming a mocap 30x better than it is makes ordinary noise fail the gate.
    registry.set("EKF_MOC_P_NOISE", 1e-4)
    _, states, _ = fly(hover_truth, Sensors(), seed=10, nav_filter=nf)
    assert states[-1].health.mocap_rejected > 50


def test_imu_gap_restarts_alignment(hover_truth: Truth) -> None:
    nf, _, _ = fly(hover_truth, Sensors(), seed=12)
    assert nf.aligned
    t = nf.t_us + 200_000  # 0.2 s without IMU samples: more than EKF_MAX_DT
    still_accel = quat_to_rotmat(hover_truth.q[-1]).T @ -GRAVITY_NED_MPS2
    nf.predict(t, np.zeros(3), still_accel)
    assert not nf.aligned and nf.realignments == 1
    assert not nf.nav_state().health.healthy
    for k in range(1, 110):  # 1.1 s of still samples, then a mocap fix gives the yaw
        nf.predict(t + k * IMU_DT_US, np.zeros(3), still_accel)
        nf.update_mocap(t + k * IMU_DT_US, hover_truth.pos[-1], hover_truth.q[-1])
    assert nf.aligned
    assert attitude_error_rad(nf.nav_state().q_ned_frd, hover_truth.q[-1]) < np.radians(0.5)


def test_missing_parameter_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="EKF_GYR_NOISE"):
        NavigationFilter({})
