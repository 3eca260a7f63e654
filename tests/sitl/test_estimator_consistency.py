"""The navigation filter's consistency and accuracy over 30 seeded Monte Carlo SITL flights.

One sitl.world.World flies 30 helicopters (each its own airframe variation, IMU turn-on biases
and noise, mocap noise) through the same take-off and figure-of-eight on truth
(sitl.estimator_eval); the recorded sensor data are replayed through the filter and its NEES /
NIS averaged over the runs are held against their chi-square intervals. The negative control —
process noise x0.1 — must fail the same test, or the test proves nothing.

Accuracy floors are the measured figures of docs/estimation.md with margin, so that a
regression is caught.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.estimator_eval.metrics import accuracy, consistency
from sitl.estimator_eval.recording import FlightRecord, record_flights
from sitl.estimator_eval.replay import replay
from sitl.estimator_eval.tuning import tuning_for

pytestmark = pytest.mark.sitl

N_RUNS = 30
DURATION_S = 7.0
FROM_S = 3.0  # after take-off: judged in the climb-out, the settle and the figure's start
PROCESS_NOISE = ("EKF_GYR_NOISE", "EKF_ACC_NOISE", "EKF_GYR_B_NOISE", "EKF_ACC_B_NOISE")


@pytest.fixture(scope="module")
def mpu_flights() -> FlightRecord:
    return record_flights(N_RUNS, DURATION_S, "mpu6000", seed=11)


@pytest.fixture(scope="module")
def mpu_runs(mpu_flights: FlightRecord) -> list:
    return [replay(mpu_flights, i) for i in range(N_RUNS)]


def test_default_tuning_is_the_mpu6000_tuning() -> None:
    """The autopilot's defaults are the datasheet tuning of the default IMU preset."""
    from autopilot.estimation import ESTIMATION_PARAMS

    defaults = {spec.name: spec.default for group in ESTIMATION_PARAMS for spec in group}
    for name, value in tuning_for("mpu6000").items():
        assert defaults[name] == pytest.approx(value, rel=0.07), name


def test_default_tuning_is_consistent(mpu_flights: FlightRecord, mpu_runs: list) -> None:
    c = consistency(mpu_flights, mpu_runs, FROM_S)
    assert c.consistent, (c.nees_inside, c.nis_inside, c.nees_bounds, c.anees, c.anis)


def test_negative_control_process_noise_x01_fails(mpu_flights: FlightRecord) -> None:
    tuning = tuning_for("mpu6000")
    # Q x0.1 is the noise densities x sqrt(0.1): Q holds their squares.
    low_q = {name: tuning[name] * math.sqrt(0.1) for name in PROCESS_NOISE}
    runs = [replay(mpu_flights, i, params=low_q) for i in range(N_RUNS)]
    c = consistency(mpu_flights, runs, FROM_S)
    assert not c.consistent
    assert c.nees_inside < 0.2 and np.median(c.anees) > c.nees_bounds[1], c.anees


def test_accuracy_floors_with_mocap(mpu_flights: FlightRecord, mpu_runs: list) -> None:
    a = accuracy(mpu_flights, mpu_runs, FROM_S)
    assert a.att_deg < 0.3, a
    assert a.pos_m < 1.5e-3, a
    assert a.vel_mps < 8e-3, a
    assert a.gyro_bias_degps < 0.05, a
    assert a.accel_bias_mps2 < 0.06, a
    assert a.gyro_bias_converge_s < 1.0, a


def test_memsense_accuracy_floors() -> None:
    """The paper's noisier IMU with its own tuning (its 30-run consistency is a figure of
    docs/estimation.md, measured by bench/bench_estimators.py --consistency)."""
    flights = record_flights(6, DURATION_S, "memsense", seed=12)
    runs = [replay(flights, i, params=tuning_for("memsense")) for i in range(6)]
    a = accuracy(flights, runs, FROM_S)
    assert a.att_deg < 0.9 and a.pos_m < 2e-3 and a.vel_mps < 0.015, a


def test_without_mocap_attitude_holds_and_health_says_so(mpu_flights: FlightRecord) -> None:
    runs = [replay(mpu_flights, i, with_mocap=False) for i in range(5)]
    err = np.concatenate([r.err[r.aligned] for r in runs])
    att_deg = np.rad2deg(np.linalg.norm(err[:, 6:9], axis=1))
    assert np.percentile(att_deg, 95) < 5.0
    assert not any(r.healthy.any() for r in runs)
