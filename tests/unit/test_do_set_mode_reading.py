"""DO_SET_MODE's two layouts: PX4's (MAVSDK, pymavlink's PX4 path) and ArduCopter's (MAVProxy's
`mode NAME` for our identity), told apart by the base mode and whether the vehicle flies."""

from __future__ import annotations

import math

import pytest

from autopilot.mavlink.commands import Command, mode_from_do_set_mode
from dialect import mavlink
from flightcore.modes import FlightMode

pytestmark = pytest.mark.unit

BARE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARMED = BARE | mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # what MAVSDK sends once armed
PX4_POSCTL_FLAGS = 81  # pymavlink's px4_map base mode for POSCTL (custom | stabilize | manual)


def read(p1: float, p2: float, p3: float = 0.0, airborne: bool = False) -> FlightMode:
    cmd = Command(mavlink.MAV_CMD_DO_SET_MODE, (p1, p2, p3, 0, 0, 0, 0), None, (255, 230))
    return mode_from_do_set_mode(cmd, airborne)


# MAVProxy 1.8.75 names -> pymavlink ArduCopter number -> what a MAVProxy user expects.
MAVPROXY_IN_FLIGHT = {
    "STABILIZE": (0, FlightMode.STABILIZED),
    "ALT_HOLD": (2, FlightMode.ALTCTL),
    "AUTO": (3, FlightMode.MISSION),
    "GUIDED": (4, FlightMode.HOLD),
    "LOITER": (5, FlightMode.HOLD),
    "RTL": (6, FlightMode.RETURN),
    "LAND": (9, FlightMode.LAND),
    "POSHOLD": (16, FlightMode.POSCTL),
}


@pytest.mark.parametrize("name", MAVPROXY_IN_FLIGHT)
def test_mavproxy_names_in_flight(name: str) -> None:
    number, expected = MAVPROXY_IN_FLIGHT[name]
    assert read(BARE, number, airborne=True) is expected


@pytest.mark.parametrize("airborne", [False, True])
def test_mavsdk_px4_main_and_sub_modes(airborne: bool) -> None:
    base = ARMED if airborne else BARE  # MAVSDK's base mode says armed exactly when it is
    assert read(base, 6, 0, airborne) is FlightMode.OFFBOARD
    assert read(base, 3, 0, airborne) is FlightMode.POSCTL
    assert read(base, 2, 0, airborne) is FlightMode.ALTCTL
    assert read(base, 4, 3, airborne) is FlightMode.HOLD
    assert read(base, 4, 4, airborne) is FlightMode.MISSION
    assert read(base, 4, 6, airborne) is FlightMode.LAND
    assert read(PX4_POSCTL_FLAGS, 3, 0, airborne) is FlightMode.POSCTL  # pymavlink set_mode_px4


def test_whole_custom_mode_whatever_the_state() -> None:
    for airborne in (False, True):
        assert read(BARE, FlightMode.OFFBOARD.custom_mode, 0, airborne) is FlightMode.OFFBOARD
        assert read(ARMED, FlightMode.HOLD.custom_mode, 0, airborne) is FlightMode.HOLD


def test_on_the_ground_px4_first_then_arducopter() -> None:
    assert read(BARE, 6) is FlightMode.OFFBOARD  # MAVSDK may start offboard before arming
    assert read(BARE, 3) is FlightMode.POSCTL
    assert read(BARE, 5) is FlightMode.HOLD  # PX4 ACRO is none of ours: ArduCopter LOITER
    assert read(BARE, 9) is FlightMode.LAND
    assert read(BARE, 0) is FlightMode.STABILIZED


@pytest.mark.parametrize("number, name", [(1, "ACRO"), (7, "CIRCLE"), (11, "11")])
def test_arducopter_modes_we_lack_are_refused_by_name(number: int, name: str) -> None:
    with pytest.raises(ValueError, match=f"ArduCopter mode {name} not available"):
        read(BARE, number, airborne=True)


def test_nan_params_are_not_given() -> None:
    assert read(math.nan, 3, math.nan) is FlightMode.POSCTL  # base NaN: custom, sub NaN: 0
