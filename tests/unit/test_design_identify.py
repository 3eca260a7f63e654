"""Identification recovers known parameters from data a known acceleration model generated."""

from __future__ import annotations

import numpy as np
import pytest

from design.flightdata import FlightDataError
from design.identify import (
    LinearModel,
    fit_least_squares,
    open_loop_errors,
    refine_multistep,
    simulate_accel,
)
from design.model import COEFF_NAMES, AccelModel
from design.synthetic import coax_like_model, generate

pytestmark = pytest.mark.unit


def test_least_squares_then_multistep_recovers_the_generating_model() -> None:
    truth = coax_like_model()
    data = [generate(truth, 30.0, seed) for seed in (1, 2)]
    ls = fit_least_squares(data)
    # Central differences approximate the discrete model to O(dt): close already ...
    np.testing.assert_allclose(ls.taus_s, truth.taus_s, atol=0.021)
    np.testing.assert_allclose(ls.coeffs, truth.coeffs, rtol=0.06, atol=0.02)
    # ... and the multi-step refinement, on the model's own discretisation, lands on it.
    refined = refine_multistep(ls, data, horizon_s=0.5, segments_per_flight=24, seed=0)
    np.testing.assert_allclose(refined.taus_s, truth.taus_s, rtol=1e-3)
    np.testing.assert_allclose(refined.coeffs, truth.coeffs, rtol=1e-3, atol=1e-4)


def test_multistep_refinement_finds_a_lag_off_the_grid_in_noisy_data() -> None:
    truth = coax_like_model(taus_s=(0.17, 0.115, 0.07, 1.3))
    data = [generate(truth, 30.0, seed, noise=0.002) for seed in (3, 4)]
    ls = fit_least_squares(data)
    refined = refine_multistep(ls, data, horizon_s=0.5, segments_per_flight=24, seed=0)
    np.testing.assert_allclose(refined.taus_s, truth.taus_s, rtol=0.1)
    big = np.abs(truth.coeffs) > 0.5  # small ones (offsets, weak damping) judged absolutely
    np.testing.assert_allclose(refined.coeffs[big], truth.coeffs[big], rtol=0.1)
    np.testing.assert_allclose(refined.coeffs[~big], truth.coeffs[~big], atol=0.05)
    held_out = [generate(truth, 20.0, 9)]
    err = open_loop_errors(lambda d, s, h: simulate_accel(refined, d, s, h), held_out)
    assert err["1"]["vel_mps"] < 0.05 and err["2"]["rate_radps"] < 0.1


def test_the_acceleration_model_beats_the_linear_baseline_at_long_horizons() -> None:
    truth = coax_like_model()
    train = [generate(truth, 30.0, s, noise=0.002) for s in (5, 6)]
    test = [generate(truth, 20.0, 7)]
    accel = fit_least_squares(train)
    linear = LinearModel.fit(train)
    e_acc = open_loop_errors(lambda d, s, h: simulate_accel(accel, d, s, h), test)
    e_lin = open_loop_errors(linear.simulate, test)
    assert e_acc["2"]["vel_mps"] < e_lin["2"]["vel_mps"]
    assert e_lin["0.1"]["vel_mps"] < 0.05  # the baseline is a fair one at short horizons


def test_model_file_round_trip() -> None:
    model = coax_like_model()
    model.provenance = {"logs": ["a.usflog"], "variant_seed": 3}
    back = AccelModel.from_json(model.to_json())
    np.testing.assert_array_equal(back.coeffs, model.coeffs)
    np.testing.assert_array_equal(back.taus_s, model.taus_s)
    assert back.provenance == model.provenance and len(COEFF_NAMES) == 23


def test_short_or_unexcited_data_is_refused_naming_what_is_missing() -> None:
    truth = coax_like_model()
    with pytest.raises(FlightDataError, match="too short"):
        fit_least_squares([generate(truth, 3.0, 1)])
    quiet_yaw = generate(truth, 20.0, 1, excite=(0.06, 0.0, 0.06, 0.06))
    with pytest.raises(FlightDataError, match="no excitation on yaw"):
        fit_least_squares([quiet_yaw])
    with pytest.raises(FlightDataError, match="no flight data"):
        fit_least_squares([])
