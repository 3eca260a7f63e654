"""What a vehicle did in one step, handed to its shell (the flight log recorder) as one record.

The vehicle knows nothing of files: the process shell (autopilot/runtime.py) or an in-process
fleet reads `Vehicle.last_step` after each step and feeds it to its FlightRecorder.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.commander_api import CommanderStatus, Event
from autopilot.control import ControlDemand
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint


@dataclass(frozen=True, slots=True)
class StepRecord:
    """One step of a vehicle at t_us (its sensor frame's time).

    demand: the controller's demands (None when the motors were stopped: disarmed, or the
    first frame). param_changes: (t_us, name, value) of every parameter accepted since the
    previous step, in order.
    """

    t_us: int
    frame: SensorFrame
    nav: NavState
    setpoint: Setpoint
    demand: ControlDemand | None
    actuators: ActuatorFrame
    status: CommanderStatus
    events: tuple[Event, ...]
    param_changes: tuple[tuple[int, str, float], ...]
