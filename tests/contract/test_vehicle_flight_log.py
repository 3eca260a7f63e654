"""The vehicle writes no file and starts no thread; its shell records what it did each step.

The in-process vehicle of the contract harness, resting on the floor, armed and disarmed over
MAVLink with a parameter change in flight: a FlightRecorder fed `Vehicle.last_step` writes one
flight log holding the sensor frames, estimates, setpoints, demands, actuators, events and the
change.
"""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from autopilot.flightlog import FlightRecorder, read_flight_log
from dialect import mavlink
from tests.contract.harness import Gcs, RestingWorld, make_vehicle

pytestmark = pytest.mark.contract


def test_an_in_process_vehicle_starts_no_thread_and_writes_nothing(tmp_path: Path) -> None:
    before = set(threading.enumerate())
    vehicle = make_vehicle(sysid=2)
    world, gcs = RestingWorld(vehicle), Gcs(vehicle)
    world.run_s(3.0)
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(2, 1))
    world.run_s(1.0)
    assert vehicle.commander.status().armed
    assert set(threading.enumerate()) == before
    assert list(tmp_path.iterdir()) == []
    step = vehicle.last_step
    assert step is not None and step.t_us == world.t_us and step.status.armed
    assert step.demand is not None and step.actuators == world.acts[-1]


def test_the_shell_records_one_flight_from_the_steps(tmp_path: Path) -> None:
    vehicle = make_vehicle(sysid=3)
    world, gcs = RestingWorld(vehicle), Gcs(vehicle)
    recorder = FlightRecorder(tmp_path, 3)

    def fly_s(seconds: float) -> None:
        for _ in range(round(seconds * 400)):
            world.run_s(0.0025)
            assert vehicle.last_step is not None
            recorder.record(vehicle.last_step, vehicle.params_view)

    fly_s(3.0)
    assert recorder.paths == []  # nothing before arming
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(3, 1))
    fly_s(1.0)
    gcs.send(gcs.mav.param_set_encode(3, 1, b"MOT_MIN", 0.2, mavlink.MAV_PARAM_TYPE_REAL32))
    fly_s(0.5)
    gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196, target=(3, 1))
    fly_s(0.5)
    recorder.close()
    assert len(recorder.paths) == 1
    log = read_flight_log(recorder.paths[0])
    assert log.params["MOT_MIN"] == pytest.approx(0.15)  # the value at arming
    changes = log.records["param"]
    assert [n.decode() for n in changes["name"]] == ["MOT_MIN"]
    assert changes["value"][0] == pytest.approx(0.2)
    actuators = log.records["actuators"]
    assert len(log.records["sensors"]) == len(log.records["nav"]) == len(actuators)
    assert 500 <= len(actuators) <= 700  # 1.5 s at 400 Hz, arming to the disarm step
    # The controller's demands, every step the motors ran (not the step that disarmed).
    demand = log.records["demand"]
    assert len(actuators) - 2 <= len(demand) < len(actuators)
    assert set(demand["collective"].round(3)) <= {0.0, 0.6}
    texts = [t.decode() for t in log.records["event"]["text"]]
    assert any("Armed" in t or "armed" in t for t in texts), texts
