"""Per-airframe variations: seeded, a few percent, and applied to the JSBSim model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sitl.airframe import Airframe
from sitl.variation import AirframeVariation

pytestmark = pytest.mark.unit

SCALES = (
    "motor_scale_upper",
    "motor_scale_lower",
    "thrust_scale_upper",
    "thrust_scale_lower",
    "torque_scale_upper",
    "torque_scale_lower",
)


def test_default_is_nominal() -> None:
    v = AirframeVariation()
    assert v.is_nominal()
    assert all(getattr(v, f) == 1.0 for f in SCALES)
    assert v.payload_kg == 0.0 and v.cg_offset_frd_m == (0.0, 0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.payload_kg = 1.0  # type: ignore[misc]


def test_sample_is_seeded_and_airframes_differ() -> None:
    a, b, c = AirframeVariation.sample(7), AirframeVariation.sample(7), AirframeVariation.sample(8)
    assert a == b
    assert a != c
    assert not a.is_nominal()
    samples = [AirframeVariation.sample(s) for s in range(300)]
    assert len(set(samples)) == 300


def test_sample_spread_is_a_few_percent() -> None:
    spread = 0.03
    samples = [AirframeVariation.sample(s, spread) for s in range(400)]
    for name in SCALES:
        x = np.array([getattr(v, name) for v in samples])
        assert np.all(np.abs(x - 1.0) <= 3.0 * spread + 1e-12)
        assert abs(x.mean() - 1.0) < 0.3 * spread
        assert x.std() == pytest.approx(spread, rel=0.2)
    roll = np.array([v.servo_roll_offset for v in samples])
    assert roll.std() == pytest.approx(spread, rel=0.2)
    payload = np.array([v.payload_kg for v in samples])
    assert payload.std() == pytest.approx(spread * 0.302, rel=0.2)
    # Different fields draw independent numbers.
    up = np.array([v.thrust_scale_upper for v in samples])
    low = np.array([v.thrust_scale_lower for v in samples])
    assert abs(np.corrcoef(up, low)[0, 1]) < 0.2


def test_zero_spread_is_nominal() -> None:
    assert AirframeVariation.sample(3, 0.0).is_nominal()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"thrust_scale_upper": float("nan")},
        {"motor_scale_lower": 2.0},
        {"servo_roll_offset": 0.9},
        {"cg_offset_frd_m": (0.0, 0.0)},
        {"cg_offset_frd_m": (0.5, 0.0, 0.0)},
    ],
)
def test_bad_variation_is_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        AirframeVariation(**kwargs)


@pytest.mark.parametrize(("seed", "spread"), [(-1, 0.03), (1, 0.5), (1, float("nan"))])
def test_bad_sample_arguments_are_refused(seed: int, spread: float) -> None:
    with pytest.raises(ValueError):
        AirframeVariation.sample(seed, spread)


def test_variation_reaches_the_model_through_properties() -> None:
    var = AirframeVariation(
        motor_scale_upper=1.02,
        thrust_scale_lower=0.97,
        torque_scale_upper=1.01,
        servo_pitch_offset=-0.05,
        payload_kg=0.030,
        cg_offset_frd_m=(0.02, -0.01, 0.0),
    )
    nominal = Airframe("coax")
    af = Airframe("coax", variation=var)
    assert af.property("fcs/param/omega-max-upper-radps") == pytest.approx(320.0 * 1.02)
    assert af.property("fcs/param/kt-lower-Ns2") == pytest.approx(3.15e-5 * 0.97)
    assert af.property("fcs/param/km-upper-Nms2") == pytest.approx(9.97e-7 * 1.01)
    assert af.property("fcs/var/servo-pitch-offset") == pytest.approx(-0.05)
    # JSBSim's own unit constants round at the 1e-8 level.
    assert af.mass_kg == pytest.approx(0.302 + 0.030, rel=1e-6)
    assert nominal.mass_kg == pytest.approx(0.302, rel=1e-6)
    # CG moves by payload / total mass of the offset; structural x is aft (inches).
    dx_m = (af.property("inertia/cg-x-in") - nominal.property("inertia/cg-x-in")) * 0.0254
    dy_m = (af.property("inertia/cg-y-in") - nominal.property("inertia/cg-y-in")) * 0.0254
    assert -dx_m == pytest.approx(0.02 * 0.030 / 0.332, rel=1e-6)
    assert dy_m == pytest.approx(-0.01 * 0.030 / 0.332, rel=1e-6)
    # A heavier airframe still rests on its skids, a little lower.
    assert af.truth().on_ground
    assert af.cg_height_at_rest_m < nominal.cg_height_at_rest_m + 1e-3
