"""The navigation filter's forms — batch UKF, square-root UKF, EKF — against filterpy's reference
UKF on identical inputs, and each core on its own."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
from autopilot.estimation.ekf import ExtendedKf, jacobian
from autopilot.estimation.sqrt_ukf import SquareRootUkf, upper_sqrt
from autopilot.params import ParamRegistry
from tests.unit.test_ukf import GYRO_BIAS_RADPS, Sensors, Truth, fly, make_truth, steady_errors

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def manoeuvre() -> Truth:
    return make_truth(10.0, manoeuvre=True)


def _head(truth: Truth, n: int) -> Truth:
    return Truth(*(getattr(truth, f)[:n] for f in ("t_us", "pos", "vel", "q", "gyro", "accel")))


AGREEMENT_SENSORS = Sensors(
    gyro_bias_radps=GYRO_BIAS_RADPS, accel_bias_mps2=np.array([0.1, -0.1, 0.05])
)


@pytest.fixture(scope="module")
def reference_run(manoeuvre: Truth) -> tuple[NavigationFilter, list]:
    """filterpy's stock UKF over 400 IMU steps (300 after alignment, mocap, sonar, gates)."""
    ref_nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), reference=True)
    ref, ref_states, _ = fly(_head(manoeuvre, 400), AGREEMENT_SENSORS, seed=21, nav_filter=ref_nf)
    return ref, ref_states


@pytest.mark.parametrize("form", ["ukf", "srukf"])
def test_fast_forms_agree_with_the_filterpy_reference(
    manoeuvre: Truth, reference_run: tuple[NavigationFilter, list], form: str
) -> None:
    ref, ref_states = reference_run
    short, sensors = _head(manoeuvre, 400), AGREEMENT_SENSORS
    nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form=form)
    fast, fast_states, _ = fly(short, sensors, seed=21, nav_filter=nf)
    assert ref.aligned and fast.aligned
    scale = np.abs(ref.covariance).max()
    np.testing.assert_allclose(fast.state, ref.state, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.covariance, ref.covariance, rtol=1e-8, atol=1e-12 * scale)
    np.testing.assert_allclose(fast_states[-1].q_ned_frd, ref_states[-1].q_ned_frd, atol=1e-12)


def _toy_fx(x: np.ndarray, dt: float) -> np.ndarray:
    """A nonlinear 4-state model (pendulum angle, rate, two coupled states), batch or single."""
    x = np.atleast_2d(x)
    out = np.empty_like(x)
    out[:, 0] = x[:, 0] + dt * x[:, 1]
    out[:, 1] = x[:, 1] - dt * 9.8 * np.sin(x[:, 0])
    out[:, 2] = x[:, 2] + dt * x[:, 3] * np.cos(x[:, 0])
    out[:, 3] = 0.99 * x[:, 3]
    return out


def _toy_hx(x: np.ndarray) -> np.ndarray:
    x = np.atleast_2d(x)
    return np.column_stack((np.sin(x[:, 0]) + x[:, 2], x[:, 2] * x[:, 3]))


def test_square_root_core_matches_filterpy_step_by_step() -> None:
    rng = np.random.default_rng(3)
    points = MerweScaledSigmaPoints(4, alpha=1.0, beta=2.0, kappa=0.0)
    ref = UnscentedKalmanFilter(
        4, 2, 0.02, lambda x: _toy_hx(x)[0], lambda x, dt: _toy_fx(x, dt)[0], points
    )
    sr = SquareRootUkf(4, points, _toy_fx)
    x0, p0 = np.array([0.3, -0.2, 1.0, 0.5]), np.diag([0.05, 0.1, 0.2, 0.1])
    q = np.diag([1e-5, 1e-4, 1e-5, 1e-4])
    r = np.diag([1e-3, 2e-3])
    ref.x, ref.P, ref.Q, ref.R = x0.copy(), p0.copy(), q, r
    sr.x, sr.P, sr.Q = x0.copy(), p0.copy(), q
    for _ in range(50):
        ref.predict()
        sr.predict(0.02)
        # Several updates between two predictions; filterpy's update reuses its sigmas_f, so
        # redraw them from the current (x, P) as the square-root form does.
        for _ in range(3):
            z = _toy_hx(sr.x)[0] + rng.normal(0.0, 0.03, 2)
            ref.sigmas_f = points.sigma_points(ref.x, ref.P)
            ref.update(z)
            sr.update(z, r, _toy_hx)
            np.testing.assert_allclose(sr.x, ref.x, rtol=1e-10, atol=1e-13)
            np.testing.assert_allclose(sr.P, ref.P, rtol=1e-9, atol=1e-14)
            np.testing.assert_allclose(sr.y, ref.y, rtol=1e-9, atol=1e-13)


def test_square_root_factor_is_upper_triangular_with_positive_diagonal() -> None:
    points = MerweScaledSigmaPoints(4, alpha=1.0, beta=2.0, kappa=0.0)
    sr = SquareRootUkf(4, points, _toy_fx)
    sr.x, sr.P, sr.Q = np.array([0.3, -0.2, 1.0, 0.5]), np.eye(4) * 0.1, np.eye(4) * 1e-4
    sr.predict(0.02)
    sr.update(np.array([1.2, 0.4]), np.eye(2) * 1e-3, _toy_hx)
    assert np.allclose(np.tril(sr.U, -1), 0.0)
    assert np.all(np.diag(sr.U) > 0.0)


def test_upper_sqrt_handles_semi_definite_and_refuses_indefinite() -> None:
    m = np.diag([1.0, 0.0, 4.0])
    u = upper_sqrt(m)
    np.testing.assert_allclose(u.T @ u, m, atol=1e-12)
    with pytest.raises(ValueError):
        upper_sqrt(np.diag([1.0, -1.0, 1.0]))


def test_square_root_core_refuses_negative_centre_weight() -> None:
    points = MerweScaledSigmaPoints(4, alpha=1e-3, beta=2.0, kappa=0.0)
    with pytest.raises(ValueError, match="non-negative"):
        SquareRootUkf(4, points, _toy_fx)


def test_ekf_jacobian_is_the_analytic_one() -> None:
    x = np.array([0.4, -1.3, 0.7, 2.0])
    value, jac = jacobian(lambda s: _toy_hx(s), x)
    expected = np.array([[np.cos(0.4), 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 0.7]])
    np.testing.assert_allclose(value, _toy_hx(x)[0])
    np.testing.assert_allclose(jac, expected, atol=1e-8)


def test_ekf_core_equals_the_kalman_filter_on_a_linear_model() -> None:
    f = np.array([[1.0, 0.1], [0.0, 1.0]])
    h = np.array([[1.0, 0.0]])
    ekf = ExtendedKf(2, lambda s, dt: s @ f.T)
    ekf.x, ekf.P, ekf.Q = np.array([1.0, 0.5]), np.eye(2), np.eye(2) * 1e-3
    x, p = ekf.x.copy(), ekf.P.copy()
    ekf.predict(0.1)
    x, p = f @ x, f @ p @ f.T + ekf.Q
    r = np.array([[0.04]])
    ekf.update(np.array([1.2]), r, lambda s: s @ h.T)
    k = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
    np.testing.assert_allclose(ekf.x, x + k @ (np.array([1.2]) - h @ x), atol=1e-9)
    np.testing.assert_allclose(ekf.P, (np.eye(2) - k @ h) @ p, atol=1e-9)


def test_ekf_form_tracks_the_manoeuvre(manoeuvre: Truth) -> None:
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS, accel_bias_mps2=np.array([0.2, -0.15, 0.1]))
    nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form="ekf")
    _, states, _ = fly(manoeuvre, sensors, seed=22, nav_filter=nf)
    err = steady_errors(manoeuvre, states, from_s=6.0)
    assert err["pos_max_m"] < 0.02 and err["att_max_deg"] < 1.0, err


def test_unknown_form_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="form"):
        NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form="particle")
    with pytest.raises(ValueError, match="reference"):
        NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form="srukf", reference=True)
