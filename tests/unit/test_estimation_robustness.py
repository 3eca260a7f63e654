"""Robustness of every form of the navigation filter: several updates between predictions, long
seeded runs with outliers, gating, sonar dropouts and max-range returns, mocap latency, mocap
loss and re-acquisition. Synthetic flights of tests/unit/test_ukf.py, judged in SI units."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
from autopilot.params import ParamRegistry
from flightcore.rotation import quat_to_rotmat
from tests.unit import test_ukf
from tests.unit.test_ukf import (
    GYRO_BIAS_RADPS,
    MAG_REF_NED_GAUSS,
    Sensors,
    Truth,
    attitude_error_rad,
    fly,
    make_truth,
    steady_errors,
)

pytestmark = pytest.mark.unit

FORMS = ["ukf", "srukf", "ekf"]


@pytest.fixture(scope="module")
def manoeuvre() -> Truth:
    return make_truth(10.0, manoeuvre=True)


@pytest.fixture(scope="module")
def hover() -> Truth:
    return make_truth(10.0, manoeuvre=False)


def _filter(form: str, **overrides: float) -> NavigationFilter:
    registry = ParamRegistry(ESTIMATION_PARAMS)
    for name, value in overrides.items():
        registry.set(name, value)
    return NavigationFilter(registry, form=form)


def _assert_spd(p: np.ndarray) -> None:
    np.testing.assert_allclose(p, p.T, rtol=0.0, atol=1e-15 * np.abs(p).max())
    assert np.linalg.eigvalsh(0.5 * (p + p.T)).min() > 0.0


@pytest.mark.parametrize("form", FORMS)
def test_several_updates_between_predictions_keep_p_spd(manoeuvre: Truth, form: str) -> None:
    rng = np.random.default_rng(31)
    nf = _filter(form)
    for k, t_us in enumerate(manoeuvre.t_us[:400]):
        nf.predict(int(t_us), manoeuvre.gyro[k], manoeuvre.accel[k])
        q_true, pos = manoeuvre.q[k], manoeuvre.pos[k]
        # mocap, then mag, then sonar, then mocap again — four updates in one interval.
        nf.update_mocap(int(t_us), pos + rng.normal(0, 1e-3, 3), q_true)
        nf.update_mag(int(t_us), quat_to_rotmat(q_true).T @ MAG_REF_NED_GAUSS)
        nf.update_sonar(int(t_us), -pos[2] / quat_to_rotmat(q_true)[2, 2])
        nf.update_mocap(int(t_us), pos + rng.normal(0, 1e-3, 3), q_true)
        if nf.aligned:
            _assert_spd(nf.covariance)


@pytest.mark.parametrize("form", FORMS)
def test_long_seeded_run_with_outliers_of_every_kind(form: str) -> None:
    """20 s of manoeuvre, every 37th mocap sample 20 sigma off: no linear-algebra failure,
    every outlier rejected and counted, P stays SPD, the estimate unharmed."""
    truth = make_truth(20.0, manoeuvre=True)
    nf = _filter(form)
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    nf, states, counts = fly(truth, sensors, seed=32, nav_filter=nf, outlier_every=37)
    health = nf.nav_state().health
    assert counts["outliers"] > 30
    assert health.mocap_rejected == counts["outliers"]
    _assert_spd(nf.covariance)
    err = steady_errors(truth, states, from_s=8.0)
    assert err["pos_max_m"] < 0.02 and err["att_max_deg"] < 1.0, err


@pytest.mark.parametrize("form", FORMS)
def test_sonar_spikes_of_20_sigma_are_rejected_counted_and_change_nothing(
    hover: Truth, form: str
) -> None:
    nf, _, _ = fly(hover, Sensors(), seed=37, nav_filter=_filter(form))
    x, p = nf.state, nf.covariance
    height = -nf.nav_state().pos_ned_m[2]
    for _ in range(20):
        assert nf.update_sonar(nf.t_us, height + 20 * (0.02 + 0.01 * height)) is False
    assert nf.nav_state().health.sonar_rejected == 20
    np.testing.assert_array_equal(nf.state, x)
    np.testing.assert_array_equal(nf.covariance, p)


@pytest.mark.parametrize("form", ["ukf", "srukf"])
def test_sonar_dropouts_and_max_range_returns_do_not_bias_altitude(hover: Truth, form: str) -> None:
    """No mocap (altitude from sonar alone): 30 % of pings lost, 20 % read the 6 m maximum
    (what a rangefinder says for "no echo"). The altitude must match a clean run's.

    Not the EKF: aligned without mocap its altitude starts on the floor, where the sonar's
    range max(height, 0) has its kink; linearised there (slope 1/2), its first sonar update
    overshoots and collapses the altitude variance, and later pings are gated out (the next
    test). The unscented forms spread their sigma points across the kink and converge."""
    results = {}
    for label, faulty in (("clean", False), ("faulty", True)):
        nf = _filter(form)
        rng = np.random.default_rng(34)
        alt_err, fused, max_range_fused = [], 0, 0
        for k, t_us in enumerate(hover.t_us):
            gyro = hover.gyro[k] + rng.normal(0.0, 8.7e-4, 3)
            accel = hover.accel[k] + rng.normal(0.0, 3.9e-2, 3)
            nf.predict(int(t_us), gyro, accel)
            nf.update_mag(
                int(t_us), quat_to_rotmat(hover.q[k]).T @ MAG_REF_NED_GAUSS + rng.normal(0, 3e-3, 3)
            )
            if k % 8 == 0:
                r_true = -hover.pos[k][2] / quat_to_rotmat(hover.q[k])[2, 2]
                reading = r_true + rng.normal(0.0, 0.01 + 0.01 * r_true)
                u = rng.uniform()
                if faulty and u < 0.3:
                    continue  # dropout: no reading at all
                if faulty and u < 0.5:
                    max_range_fused += nf.update_sonar(int(t_us), 6.0)
                    continue
                fused += nf.update_sonar(int(t_us), reading)
            if nf.aligned and k * 0.01 > 5.0:
                alt_err.append(nf.nav_state().pos_ned_m[2] - hover.pos[k][2])
        assert max_range_fused == 0
        results[label] = (float(np.mean(alt_err)), float(np.sqrt(np.mean(np.square(alt_err)))))
    # Unbiased: the mean altitude error stays at the clean run's level (a few mm of accel-bias
    # wander; measured 5 mm clean, 12 mm faulty), far below what one fused 6 m return does.
    assert abs(results["faulty"][0]) < 0.02, results
    assert results["faulty"][1] < 0.03, results


def test_mocap_latency_is_compensated(manoeuvre: Truth, monkeypatch: pytest.MonkeyPatch) -> None:
    """Mocap 40 ms late: stamped with its capture time it is fused where it was taken; stamped
    with its arrival it would lag ~1 m/s by 4 cm."""
    monkeypatch.setattr(test_ukf, "MOCAP_LATENCY_US", 40_000)
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    _, good, _ = fly(manoeuvre, sensors, seed=35)
    _, naive, _ = fly(manoeuvre, sensors, seed=35, stamp_arrival=True)
    good_err = steady_errors(manoeuvre, good, from_s=6.0)
    naive_err = steady_errors(manoeuvre, naive, from_s=6.0)
    assert good_err["pos_max_m"] < 0.01, good_err
    assert naive_err["pos_max_m"] > 3 * good_err["pos_max_m"], (good_err, naive_err)


@pytest.mark.parametrize("form", FORMS)
def test_mocap_loss_degrades_gracefully_and_says_so(manoeuvre: Truth, form: str) -> None:
    """Mocap lost from 5 s to 7 s (the magnetometer keeps the yaw), then back 0.3 m off (its
    rigid body re-identified): unhealthy within the timeout, position 1-sigma growing, attitude
    held; on return the position is reset to mocap and the filter is healthy again."""
    nf = _filter(form)
    rng = np.random.default_rng(36)
    shift = np.array([0.3, 0.0, 0.0])
    log = []
    for k, t_us in enumerate(manoeuvre.t_us):
        t_s = k * 0.01
        nf.predict(
            int(t_us),
            manoeuvre.gyro[k] + GYRO_BIAS_RADPS + rng.normal(0, 8.7e-4, 3),
            manoeuvre.accel[k] + rng.normal(0, 3.9e-2, 3),
        )
        mocap_on = not 5.0 <= t_s < 7.0
        if mocap_on:
            pos = manoeuvre.pos[k] + rng.normal(0, 1e-3, 3) + (shift if t_s >= 7.0 else 0.0)
            nf.update_mocap(int(t_us), pos, manoeuvre.q[k])
        if k % 2 == 0:
            mag = quat_to_rotmat(manoeuvre.q[k]).T @ MAG_REF_NED_GAUSS + rng.normal(0, 3e-3, 3)
            nf.update_mag(int(t_us), mag)
        s = nf.nav_state()
        log.append((t_s, s.health.healthy, s.health.mocap_age_s, s.pos_var_m2.max(), s))
    by_t = {round(t, 2): rest for t, *rest in log}
    assert by_t[4.9][0] and by_t[4.9][1] < 0.02
    assert not by_t[5.6][0] and by_t[5.6][1] > 0.5  # EKF_MOC_TOUT 0.5 s: says so
    var = [v for t, _, _, v, _ in log if 5.0 <= t < 7.0]
    assert all(b >= a for a, b in itertools.pairwise(var))  # dead reckoning: grows
    att = [attitude_error_rad(s.q_ned_frd, manoeuvre.q[round(t * 100)]) for t, *_, s in log]
    assert np.rad2deg(max(att[500:700])) < 2.0
    assert nf.mocap_resets == 1
    assert by_t[7.5][0]
    final = log[-1][4]
    np.testing.assert_allclose(final.pos_ned_m, manoeuvre.pos[-1] + shift, atol=0.02)


def test_ekf_linearised_at_the_floor_kink_loses_the_altitude(hover: Truth) -> None:
    """The paper's reason for the UKF, reproduced: the same start as the test above, clean
    sonar, and the EKF's altitude never converges (the UKF's does: the test above)."""
    nf = _filter("ekf")
    rng = np.random.default_rng(34)
    for k, t_us in enumerate(hover.t_us):
        nf.predict(int(t_us), hover.gyro[k] + rng.normal(0, 8.7e-4, 3), hover.accel[k])
        nf.update_mag(int(t_us), quat_to_rotmat(hover.q[k]).T @ MAG_REF_NED_GAUSS)
        if k % 8 == 0:
            nf.update_sonar(int(t_us), -hover.pos[k][2] / quat_to_rotmat(hover.q[k])[2, 2])
    err_m = abs(nf.nav_state().pos_ned_m[2] - hover.pos[-1][2])
    assert err_m > 0.5
    assert nf.nav_state().health.sonar_rejected > 50
