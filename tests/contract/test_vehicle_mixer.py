"""The vehicle's mixer is its airframe's: CA_AIRFRAME chooses it at start (the SITL sets it from the
scenario's airframe) and a change takes effect at the next arming, never in flight."""

from __future__ import annotations

import pytest

from autopilot.control import CoaxMixer, XCellMixer
from autopilot.params import ParamError
from autopilot.vehicle import Vehicle, VehicleConfig
from dialect import mavlink
from tests.contract.harness import ORIGIN, Gcs, RestingWorld, contract_core

pytestmark = pytest.mark.contract


def test_the_mixer_follows_ca_airframe_at_arming() -> None:
    config = VehicleConfig(sysid=4, origin=ORIGIN, params=(("CA_AIRFRAME", 1.0),))
    vehicle = Vehicle(config, core=contract_core())
    assert isinstance(vehicle.control.mixer, XCellMixer)
    world, gcs = RestingWorld(vehicle), Gcs(vehicle)
    world.run_s(3.0)
    vehicle.params.set("CA_AIRFRAME", 0.0)
    world.run_s(0.1)
    assert isinstance(vehicle.control.mixer, XCellMixer)  # not before arming
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(4, 1))
    world.run_s(0.2)
    assert vehicle.commander.status().armed
    assert isinstance(vehicle.control.mixer, CoaxMixer)
    vehicle.params.set("CA_AIRFRAME", 1.0)
    world.run_s(0.2)
    assert isinstance(vehicle.control.mixer, CoaxMixer)  # never in flight


def test_an_unknown_airframe_is_refused() -> None:
    with pytest.raises(ParamError, match="CA_AIRFRAME"):
        Vehicle(VehicleConfig(sysid=5, params=(("CA_AIRFRAME", 7.0),)), core=contract_core())


def test_a_value_naming_no_airframe_keeps_the_mixer_and_says_so() -> None:
    vehicle = Vehicle(VehicleConfig(sysid=6, origin=ORIGIN), core=contract_core())
    world, gcs = RestingWorld(vehicle), Gcs(vehicle, peer=("127.0.0.1", 14550))
    world.run_s(3.0)
    vehicle.params.set("CA_AIRFRAME", 0.5)  # in range for a REAL32, but no airframe
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(6, 1))
    world.run_s(0.2)
    assert vehicle.commander.status().armed
    assert isinstance(vehicle.control.mixer, CoaxMixer)
    assert "CA_AIRFRAME 0.5 unknown: mixer kept" in gcs.texts()
