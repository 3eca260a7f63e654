"""The vehicle side's one MAVLink unit converter."""

from __future__ import annotations

import math

import pytest

from autopilot.mavlink import units

pytestmark = pytest.mark.unit


def test_scales() -> None:
    assert units.deg_e7_from_deg(47.3977123) == 473977123
    assert units.deg_from_deg_e7(-1234567890) == pytest.approx(-123.456789)
    assert units.mm_from_m(1.2345) == 1234 or units.mm_from_m(1.2345) == 1235
    assert units.m_from_mm(-2500) == -2.5
    assert units.cmps_from_mps(-0.305) == -30 or units.cmps_from_mps(-0.305) == -31
    assert units.mps_from_cmps(150) == 1.5
    assert units.m_from_cm(123) == 1.23
    assert units.cm_from_m(1.234) == 123
    assert units.rad_from_cdeg(9000) == pytest.approx(math.pi / 2)
    assert units.cdeg_from_rad(-math.pi / 2) == -9000
    assert units.ms_from_us(1_234_567) == 1234
    assert units.us_from_s(0.25) == 250_000


def test_headings_wrap_into_range() -> None:
    assert units.heading_cdeg_from_rad(-math.pi / 2) == 27000
    assert units.heading_cdeg_from_rad(2 * math.pi) == 0
    assert units.heading_cdeg_from_rad(float("nan")) == 65535
    assert units.heading_deg_from_rad(-0.5 * math.pi / 180) in (359, 0)
    assert units.heading_deg_from_rad(math.radians(181)) == 181


def test_fields_clamp_instead_of_overflowing() -> None:
    assert units.cmps_from_mps(1000.0) == 32767
    assert units.cm_from_m(-1.0) == 0
    assert units.cm_from_m(1e6) == 65535
    assert units.ms_from_us(2**32 * 1000 + 5000) == 5


def test_unknowns_use_mavlink_sentinels() -> None:
    assert units.mv_from_v(float("nan")) == 65535
    assert units.mv_from_v(12.6) == 12600
    assert units.ca_from_a(float("nan")) == -1
    assert units.ca_from_a(1.5) == 150


def test_non_finite_is_refused() -> None:
    with pytest.raises(ValueError):
        units.deg_e7_from_deg(float("nan"))
    with pytest.raises(ValueError):
        units.mm_from_m(float("inf"))
