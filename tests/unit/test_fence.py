"""The arena fence (guidance/fence.py) and how the commander holds every input to it: positions
clamped or refused, velocities cut near the wall, a breach recovered from where the vehicle is,
and a crash (tilt, impact, estimate running away) disarms with its reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.commander_api import MissionItem
from autopilot.guidance.fence import ArenaFence
from autopilot.guidance.mission import NAV_WAYPOINT
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode
from tests.unit.test_commander_sim import PointMassSim

pytestmark = pytest.mark.unit

FENCE = ArenaFence(6.0, 6.0, 0.5)


def test_fence_surfaces() -> None:
    assert not FENCE.breached(np.array([5.4, 0.0, -1.0]))
    assert FENCE.breached(np.array([0.0, 5.6, -1.0]))
    assert FENCE.breached(np.array([0.0, 0.0, -5.6]))
    assert FENCE.breached(np.array([np.nan, 0.0, -1.0]))
    assert FENCE.refusal(np.array([8.0, 0.0, -1.5]), "item 2") == (
        "item 2 outside arena (r 8.0 m > 5.5 m)"
    )
    assert "above arena" in FENCE.refusal(np.array([0.0, 0.0, -5.8]))
    assert FENCE.refusal(np.array([3.0, 3.0, -2.0])) == ""
    c = FENCE.clamped(np.array([8.0, 6.0, -7.0]))
    assert math.hypot(c[0], c[1]) == pytest.approx(5.0) and c[2] == pytest.approx(-5.0)
    assert c[0] / c[1] == pytest.approx(8.0 / 6.0)  # straight in towards the centre


def test_velocity_toward_the_wall_is_cut_to_what_can_stop_in_time() -> None:
    far = FENCE.limit_velocity(np.array([0.0, 0.0, -1.5]), np.array([1.5, 0.0, -0.5]), 1.0, 1.0)
    assert np.allclose(far, [1.5, 0.0, -0.5])  # far inside: untouched
    near = FENCE.limit_velocity(np.array([4.5, 0.0, -1.5]), np.array([1.5, 0.7, 0.0]), 1.0, 1.0)
    assert near[0] == pytest.approx(1.0)  # sqrt(2 * 1 m/s^2 * 0.5 m) to the target boundary
    assert near[1] == pytest.approx(0.7)  # along the wall: kept
    at = FENCE.limit_velocity(np.array([5.0, 0.0, -1.5]), np.array([1.0, 0.0, 0.0]), 1.0, 1.0)
    assert at[0] == pytest.approx(0.0)
    inward = FENCE.limit_velocity(np.array([5.6, 0.0, -1.5]), np.array([-1.0, 0.0, 0.0]), 1.0, 1.0)
    assert inward[0] == pytest.approx(-1.0)  # back inside is always allowed
    up = FENCE.limit_velocity(np.array([0.0, 0.0, -4.5]), np.array([0.0, 0.0, -2.0]), 1.0, 2.0)
    assert up[2] == pytest.approx(-math.sqrt(2.0 * 2.0 * 0.5))
    nan = FENCE.limit_velocity(np.array([5.0, 0.0, -1.0]), np.array([np.nan, 0.0, np.nan]), 1, 1)
    assert np.isnan(nan[0]) and np.isnan(nan[2])


def _max_radius(sim: PointMassSim, seconds: float) -> float:
    worst = 0.0
    for _ in range(round(seconds * 100)):
        sim.step()
        worst = max(worst, math.hypot(sim.pos[0], sim.pos[1]))
    return worst


@pytest.mark.parametrize("alt_m", [1.5, 3.0, 5.0])
def test_offboard_position_beyond_the_wall_is_clamped_inside(alt_m: float) -> None:
    """The issue's flight: an OFFBOARD position stream 8 m east."""
    sim = PointMassSim()
    sim.armed_and_hovering(alt_m)
    sim.offboard = Setpoint(pos_ned_m=np.array([0.0, 8.0, -alt_m]))
    sim.run(0.2)  # the sim streams at 20 Hz
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    worst = _max_radius(sim, 15.0)
    assert worst < 5.05 and math.hypot(sim.pos[0], sim.pos[1]) == pytest.approx(5.0, abs=0.05)
    assert sim.event_texts().count("OFFBOARD target outside arena, clamped") == 1
    assert sim.cmd.mode is FlightMode.OFFBOARD  # flown, clamped: no breach, no failsafe


@pytest.mark.parametrize("speed_mps", [0.7, 1.5, 3.0])
def test_offboard_velocity_toward_the_wall_stops_before_the_breach_line(speed_mps: float) -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.5)
    sim.offboard = Setpoint(vel_ned_mps=np.array([speed_mps, 0.0, 0.0]))
    sim.run(0.2)  # the sim streams at 20 Hz
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    worst = _max_radius(sim, 20.0)
    assert worst < 5.5, worst  # never reached the breach line
    assert "Failsafe: geofence breach, back inside" not in sim.event_texts()


def test_climb_toward_the_ceiling_stops_below_it() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.5)
    sim.offboard = Setpoint(vel_ned_mps=np.array([0.0, 0.0, -2.0]))
    sim.run(0.2)  # the sim streams at 20 Hz
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    top = 0.0
    for _ in range(1500):
        sim.step()
        top = max(top, -sim.pos[2])
    assert top < 5.5


def test_breach_recovery_flies_from_the_vehicle_not_from_its_last_setpoint() -> None:
    """A breach with the last position setpoint far outside (the issue's defect): the recovery
    starts where the vehicle is and brings it straight back inside."""
    sim = PointMassSim()
    sim.armed_and_hovering(1.5)
    sim.pos = np.array([0.0, 5.7, -1.5])  # pushed past the breach line (a gust, a collision)
    sim.vel = np.array([0.0, 0.6, 0.0])
    worst = _max_radius(sim, 10.0)
    assert "Failsafe: geofence breach, back inside" in sim.event_texts()
    assert worst < 6.0
    assert math.hypot(sim.pos[0], sim.pos[1]) == pytest.approx(5.0, abs=0.1)


def test_mission_items_beyond_the_fence_are_refused_with_the_item() -> None:
    sim = PointMassSim()
    sim.settle()
    items = [
        MissionItem(0, NAV_WAYPOINT, np.array([1.0, 0.0, -1.5])),
        MissionItem(1, NAV_WAYPOINT, np.array([0.0, 9.0, -1.5])),
    ]
    res = sim.cmd.set_mission(items)
    assert not res.accepted and "item 1 outside arena" in res.text
    assert sim.cmd.status().mission_count == 0


@pytest.mark.parametrize(
    "cause, hurt",
    [
        ("impact", lambda sim: setattr(sim, "accel_ned_mps2", np.array([0.0, 0.0, 80.0]))),
        ("estimate diverged", lambda sim: setattr(sim, "pos", np.array([300.0, 0.0, -1.5]))),
        ("estimate diverged", lambda sim: setattr(sim, "vel", np.array([0.0, 20.0, 0.0]))),
    ],
)
def test_a_crash_disarms_and_says_why(cause: str, hurt) -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.5)
    hurt(sim)
    sim.run(0.5, until=lambda: not sim.cmd.armed)
    st = sim.cmd.status()
    assert not st.armed and st.terminated and st.failsafe == "crash"
    assert f"Failsafe: crash ({cause}), motors off" in sim.event_texts()
