"""The messages that fill a recording's truth and actuator plots: pulse widths from actuator
commands (vehicle side) and the SITL world's HIL_STATE_QUATERNION."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import dialect
from autopilot.mavlink import units
from autopilot.vehicle import DEFAULT_ORIGIN
from sitl.truth import TruthState
from sitl.truth_telemetry import TRUTH_COMPONENT, TruthTelemetry

pytestmark = pytest.mark.unit


def test_pulse_widths_span_1000_to_2000_us_and_clamp() -> None:
    assert [units.pwm_us_from_fraction(x) for x in (0.0, 0.25, 1.0, 1.7, -3.0)] == [
        1000,
        1250,
        2000,
        2000,
        1000,
    ]
    assert [units.pwm_us_from_signed(x) for x in (-1.0, 0.0, 0.5, 2.0)] == [1000, 1500, 1750, 2000]
    assert units.pwm_us_from_fraction(math.nan) == 1000  # a motor command that is not a number
    assert units.pwm_us_from_signed(math.nan) == 1500


def _truth(t_us: int, pos: tuple[float, float, float]) -> TruthState:
    half = math.radians(30.0) / 2
    return TruthState(
        t_us=t_us,
        pos_ned_m=np.array(pos),
        vel_ned_mps=np.array([0.3, -0.4, 0.0]),
        q_ned_frd=np.array([math.cos(half), 0.0, 0.0, math.sin(half)]),
        omega_frd_radps=np.array([0.01, 0.02, 0.03]),
        accel_frd_mps2=np.array([0.0, 0.0, -9.80665]),
        rotor_speed_radps=(200.0, 210.0),
        on_ground=False,
    )


def test_truth_is_sent_on_the_20_hz_grid_as_the_vehicles_board() -> None:
    tele = TruthTelemetry(DEFAULT_ORIGIN, [1, 2])
    truths = {1: _truth(0, (1.0, 2.0, -1.5)), 2: _truth(0, (-3.0, 0.5, -2.0))}
    sent_at = [t for t in range(0, 200_000, 4_000) if tele.packets(t, truths)]
    assert sent_at == [0, 52_000, 100_000, 152_000]  # 250 Hz frames: the first frame past 50 ms
    rx = dialect.codec(0, 0)
    tele = TruthTelemetry(DEFAULT_ORIGIN, [1, 2])
    msgs: list[Any] = [m for p in tele.packets(50_000, truths) for m in rx.parse_buffer(p) or []]
    assert [(m.get_srcSystem(), m.get_srcComponent()) for m in msgs] == [
        (1, TRUTH_COMPONENT),
        (2, TRUTH_COMPONENT),
    ]
    m = msgs[0]
    assert m.get_type() == "HIL_STATE_QUATERNION" and m.time_usec == 0
    ned = DEFAULT_ORIGIN.to_ned(m.lat / 1e7, m.lon / 1e7, m.alt / 1000)
    assert list(ned) == pytest.approx([1.0, 2.0, -1.5], abs=0.006)  # 1e-7 deg is ~1 cm
    assert list(m.attitude_quaternion) == pytest.approx(list(truths[1].q_ned_frd), abs=1e-7)
    assert (m.vx, m.vy, m.vz, m.true_airspeed) == (30, -40, 0, 50)
    assert m.zacc == -1000  # -1 g: what an accelerometer at rest reads


def test_a_vehicle_without_truth_is_skipped_and_a_bad_period_refused() -> None:
    tele = TruthTelemetry(DEFAULT_ORIGIN, [1, 2])
    assert len(tele.packets(0, {2: _truth(0, (0.0, 0.0, -1.0))})) == 1
    with pytest.raises(ValueError, match="positive"):
        TruthTelemetry(DEFAULT_ORIGIN, [1], period_us=0)
