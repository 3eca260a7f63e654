"""One log file per flight: naming, and opening at arming / closing at disarming.

This is shell code (it touches the file system, and its writer runs a thread): the process shell
(autopilot/runtime.py) or an in-process fleet owns the recorder and feeds it each step's
autopilot.step_record.StepRecord; the vehicle itself never opens a file. The format and the
writer live beside it.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

from autopilot.commander_api import CommanderStatus, Event
from autopilot.control.demand import ControlDemand
from autopilot.flightlog.writer import DEFAULT_QUEUE_RECORDS, FlightLogWriter
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint
from autopilot.step_record import StepRecord

SUFFIX = ".usflog"
_NAME = re.compile(r"^sys(\d+)_flight(\d+)\.usflog$")


def flight_log_name(system_id: int, flight_index: int) -> str:
    """sys<id>_flight<NNNN>.usflog: sorts by flight, names the vehicle."""
    if not 1 <= system_id <= 255 or flight_index < 0:
        raise ValueError(f"bad system id {system_id} or flight index {flight_index}")
    return f"sys{system_id}_flight{flight_index:04d}{SUFFIX}"


def next_flight_log_path(directory: Path | str, system_id: int) -> Path:
    """The path for this vehicle's next flight: one above the highest index already there."""
    directory = Path(directory)
    highest = -1
    if directory.is_dir():
        for entry in directory.iterdir():
            m = _NAME.match(entry.name)
            if m and int(m.group(1)) == system_id:
                highest = max(highest, int(m.group(2)))
    return directory / flight_log_name(system_id, highest + 1)


class FlightRecorder:
    """Keeps one FlightLogWriter open from arming to disarming. Call update() every loop step
    before that step's write_* calls; they are ignored while no flight is open.

    The step that sees the disarm still belongs to the flight (its records and events, such as
    "Landed, disarmed", go into the file); the file is closed at the next update() or close()."""

    def __init__(
        self,
        directory: Path | str,
        system_id: int,
        meta: Mapping[str, object] | None = None,
        queue_records: int = DEFAULT_QUEUE_RECORDS,
    ) -> None:
        self.directory = Path(directory)
        self.system_id = system_id
        self.meta = dict(meta or {})
        self.queue_records = queue_records
        self.writer: FlightLogWriter | None = None
        self.paths: list[Path] = []  # every flight written, oldest first
        self._closing = False

    def update(self, t_us: int, armed: bool, params: Mapping[str, float]) -> None:
        if self._closing:
            self.close()
        if armed and self.writer is None:
            self.directory.mkdir(parents=True, exist_ok=True)
            path = next_flight_log_path(self.directory, self.system_id)
            meta = {**self.meta, "system_id": self.system_id, "armed_t_us": int(t_us)}
            self.writer = FlightLogWriter(path, dict(params.items()), meta, self.queue_records)
            self.paths.append(path)
        elif not armed and self.writer is not None:
            self._closing = True

    def record(self, step: StepRecord, params: Mapping[str, float]) -> None:
        """Everything a vehicle did in one step (params: its parameters now, the snapshot a new
        flight's header takes). Parameter changes come first: they were accepted before the
        step, into the flight that was open then."""
        for t_us, name, value in step.param_changes:
            self.write_params(t_us, {name: value})
        self.update(step.t_us, step.status.armed, params)
        if self.writer is None:
            return
        self.write_sensors(step.frame)
        self.write_nav(step.nav)
        self.write_setpoint(step.t_us, step.setpoint)
        if step.demand is not None:
            self.write_demand(step.t_us, step.demand)
        self.write_actuators(step.actuators)
        self.write_status(step.t_us, step.status)
        for event in step.events:
            self.write_event(event)

    def close(self) -> None:
        """Close the open flight, if any (call at shutdown)."""
        self._closing = False
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.close()

    def write_sensors(self, frame: SensorFrame) -> None:
        if self.writer is not None:
            self.writer.write_sensors(frame)

    def write_nav(self, nav: NavState) -> None:
        if self.writer is not None:
            self.writer.write_nav(nav)

    def write_setpoint(self, t_us: int, sp: Setpoint) -> None:
        if self.writer is not None:
            self.writer.write_setpoint(t_us, sp)

    def write_demand(self, t_us: int, demand: ControlDemand) -> None:
        if self.writer is not None:
            self.writer.write_demand(t_us, demand)

    def write_actuators(self, act: ActuatorFrame) -> None:
        if self.writer is not None:
            self.writer.write_actuators(act)

    def write_event(self, event: Event) -> None:
        if self.writer is not None:
            self.writer.write_event(event)

    def write_params(self, t_us: int, values: Mapping[str, float]) -> None:
        if self.writer is not None:
            self.writer.write_params(t_us, values)

    def write_status(self, t_us: int, status: CommanderStatus) -> None:
        if self.writer is not None:
            self.writer.write_status(t_us, status)
