"""The flight-log writer: one file per flight, written by a background thread.

The control loop only enqueues the (immutable) objects it already has; packing and disk writes
happen on the writer thread, so logging never stalls the loop. The queue is bounded: when the
thread falls behind, new records are dropped and counted, and the count goes into the log
("dropped" records, and the total at close).

The objects passed in must not be mutated afterwards (frames and NavState are frozen dataclasses
whose arrays the estimator makes fresh every step).
"""

from __future__ import annotations

import json
import math
import queue
import struct
import threading
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from autopilot.commander_api import CommanderStatus, Event
from autopilot.control.demand import ControlDemand
from autopilot.flightlog import format as fmt
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint

DEFAULT_QUEUE_RECORDS = 4096  # about 10 s of a 100 Hz loop's four record kinds
FLUSH_RECORDS = 256  # about 0.6 s of a 100 Hz loop
_STOP = object()
_NAN3 = (math.nan, math.nan, math.nan)


def _vec(v: np.ndarray | None, n: int = 3) -> np.ndarray:
    return np.full(n, np.nan, dtype=np.float32) if v is None else np.asarray(v, dtype=np.float32)


def _f(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _pack_sensors(f: SensorFrame) -> tuple[Any, ...]:
    return (
        f.t_us, f.frame, _vec(f.gyro_frd_radps), _vec(f.accel_frd_mps2), _vec(f.mag_frd_gauss),
        _f(f.sonar_range_m), np.asarray(f.rotor_speed_radps, dtype=np.float32),
        f.battery_voltage_v, f.battery_current_a,
    )  # fmt: skip


def _pack_nav(n: NavState) -> tuple[Any, ...]:
    h = n.health
    return (
        n.t_us, _vec(n.pos_ned_m), _vec(n.vel_ned_mps), _vec(n.q_ned_frd, 4), _vec(n.euler_rad),
        _vec(n.omega_frd_radps), _vec(n.accel_ned_mps2), _vec(n.gyro_bias_radps),
        _vec(n.accel_bias_mps2), _vec(n.pos_var_m2), _vec(n.vel_var_m2ps2), _vec(n.att_var_rad2),
        h.converged, h.healthy, h.mocap_ratio, h.mag_ratio, h.sonar_ratio, h.mocap_rejected,
        h.mag_rejected, h.sonar_rejected, min(h.mocap_age_s, 3.0e38),
    )  # fmt: skip


def _pack_setpoint(t_us: int, sp: Setpoint) -> tuple[Any, ...]:
    present = (
        (sp.pos_ned_m, fmt.SP_POS), (sp.vel_ned_mps, fmt.SP_VEL), (sp.accel_ned_mps2, fmt.SP_ACC),
        (sp.yaw_rad, fmt.SP_YAW), (sp.yaw_rate_radps, fmt.SP_YAW_RATE), (sp.roll_rad, fmt.SP_ROLL),
        (sp.pitch_rad, fmt.SP_PITCH), (sp.thrust_frac, fmt.SP_THRUST),
    )  # fmt: skip
    flags = sum(bit for value, bit in present if value is not None) | (fmt.SP_IDLE * sp.idle)
    return (
        t_us, flags, _vec(sp.pos_ned_m), _vec(sp.vel_ned_mps), _vec(sp.accel_ned_mps2),
        _f(sp.yaw_rad), _f(sp.yaw_rate_radps), _f(sp.roll_rad), _f(sp.pitch_rad),
        _f(sp.thrust_frac),
    )  # fmt: skip


def _pack_actuators(a: ActuatorFrame) -> tuple[Any, ...]:
    return (a.t_us, a.motor_upper, a.motor_lower, a.servo_roll, a.servo_pitch, a.armed)


def _pack_event(e: Event) -> tuple[Any, ...]:
    return (e.t_us, int(e.severity), e.text.encode("utf-8")[: fmt.EVENT_TEXT_LEN])


def _pack_param(item: tuple[int, str, float]) -> tuple[Any, ...]:
    t_us, name, value = item
    return (t_us, name.encode("ascii")[: fmt.PARAM_NAME_LEN], value)


def _pack_status(item: tuple[int, CommanderStatus]) -> tuple[Any, ...]:
    t_us, s = item
    return (
        t_us, s.mode.custom_mode, s.armed, int(s.landed), s.terminated, s.mission_current,
        s.failsafe.encode("ascii")[: fmt.FAILSAFE_NAME_LEN],
    )  # fmt: skip


def _pack_demand(item: tuple[int, ControlDemand]) -> tuple[Any, ...]:
    t_us, d = item
    return (t_us, d.collective, d.yaw, d.roll_cyclic, d.pitch_cyclic)


_PACKERS: dict[int, Callable[[Any], tuple[Any, ...]]] = {
    fmt.SENSORS.type_id: _pack_sensors,
    fmt.NAV.type_id: _pack_nav,
    fmt.SETPOINT.type_id: lambda item: _pack_setpoint(*item),
    fmt.ACTUATORS.type_id: _pack_actuators,
    fmt.EVENT.type_id: _pack_event,
    fmt.PARAM.type_id: _pack_param,
    fmt.STATUS.type_id: _pack_status,
    fmt.DEMAND.type_id: _pack_demand,
}


def encode_header(params_snapshot: Mapping[str, float], meta: Mapping[str, object]) -> bytes:
    """The magic, the header length and the JSON header."""
    header = {
        "format": fmt.FORMAT_NAME,
        "version": fmt.FORMAT_VERSION,
        "byte_order": "little",
        "record_header": "u1 type id, then the type's fixed-size payload",
        "record_types": [rt.to_json() for rt in fmt.RECORD_TYPES],
        "params": {name: float(value) for name, value in params_snapshot.items()},
        "meta": dict(meta),
    }
    body = json.dumps(header, allow_nan=True, sort_keys=False).encode("utf-8")
    return fmt.MAGIC + struct.pack("<I", len(body)) + body


class FlightLogWriter:
    """Writes one flight to `path` (created, or truncated). Thread-safe to call from one
    producer (the control loop); close() flushes and joins the writer thread.

    params_snapshot: every parameter's value at the start of the flight (goes in the header).
    meta: free-form JSON-able facts for the header (vehicle id, airframe, software version).
    queue_records: bound of the queue between the loop and the writer thread.
    autostart: start the writer thread now; False leaves it to start() (records queue up, then
        drop, until it runs: how tests make a writer that has fallen behind).
    """

    def __init__(
        self,
        path: Path | str,
        params_snapshot: Mapping[str, float] | None = None,
        meta: Mapping[str, object] | None = None,
        queue_records: int = DEFAULT_QUEUE_RECORDS,
        autostart: bool = True,
    ) -> None:
        if queue_records < 1:
            raise ValueError(f"queue_records must be >= 1, got {queue_records}")
        self.path = Path(path)
        self._dtypes = {rt.type_id: rt.dtype for rt in fmt.RECORD_TYPES}
        self._file = self.path.open("wb")
        try:
            self._file.write(encode_header(params_snapshot or {}, meta or {}))
        except BaseException:
            self._file.close()
            raise
        self._queue: queue.Queue[object] = queue.Queue(maxsize=queue_records)
        self._dropped = 0
        self._written = 0
        self._last_status: tuple[Any, ...] | None = None
        self._closed = False
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="flightlog", daemon=True)
        if autostart:
            self._thread.start()

    def start(self) -> None:
        """Start the writer thread (only needed with autostart=False)."""
        if self._thread.ident is None and not self._closed:
            self._thread.start()

    # ------------------------------------------------------------------ producer side
    @property
    def dropped(self) -> int:
        """Records dropped so far because the writer thread fell behind."""
        return self._dropped

    @property
    def written(self) -> int:
        """Records the writer thread has written so far."""
        return self._written

    def _put(self, type_id: int, item: object) -> None:
        if self._closed:
            raise ValueError(f"flight log {self.path} is closed")
        try:
            self._queue.put_nowait((type_id, item))
        except queue.Full:
            self._dropped += 1

    def write_sensors(self, frame: SensorFrame) -> None:
        self._put(fmt.SENSORS.type_id, frame)

    def write_nav(self, nav: NavState) -> None:
        self._put(fmt.NAV.type_id, nav)

    def write_setpoint(self, t_us: int, sp: Setpoint) -> None:
        self._put(fmt.SETPOINT.type_id, (int(t_us), sp))

    def write_actuators(self, act: ActuatorFrame) -> None:
        self._put(fmt.ACTUATORS.type_id, act)

    def write_demand(self, t_us: int, demand: ControlDemand) -> None:
        self._put(fmt.DEMAND.type_id, (int(t_us), demand))

    def write_event(self, event: Event) -> None:
        self._put(fmt.EVENT.type_id, event)

    def write_events(self, events: Iterable[Event]) -> None:
        for event in events:
            self.write_event(event)

    def write_params(self, t_us: int, values: Mapping[str, float]) -> None:
        """Parameter changes at t_us (names of at most 16 ASCII characters)."""
        for name, value in values.items():
            if not (0 < len(name) <= fmt.PARAM_NAME_LEN and name.isascii()):
                raise ValueError(f"parameter name {name!r} is not 1..16 ASCII characters")
            self._put(fmt.PARAM.type_id, (int(t_us), name, float(value)))

    def write_status(self, t_us: int, status: CommanderStatus) -> None:
        """The commander's decisions; written only when mode, arming, landed state, termination,
        mission item or failsafe changed since the last call (so it can be called every step)."""
        key = (status.mode, status.armed, status.landed, status.terminated,
               status.mission_current, status.failsafe)  # fmt: skip
        if key == self._last_status:
            return
        self._last_status = key
        self._put(fmt.STATUS.type_id, (int(t_us), status))

    def close(self) -> None:
        """Flush everything queued, write the final dropped count, close the file. Idempotent.
        Raises the writer thread's error, if it had one."""
        if self._closed:
            return
        self._closed = True
        if self._thread.ident is None:
            self._thread.start()
        self._queue.put(_STOP)  # blocking: the stop marker must get in
        self._thread.join()
        if self._error is not None:
            raise OSError(f"flight log {self.path} writer failed: {self._error}") from self._error

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writer thread
    def _record(self, type_id: int, values: tuple[Any, ...]) -> bytes:
        arr = np.zeros(1, dtype=self._dtypes[type_id])
        arr[0] = values
        return bytes((type_id,)) + arr.tobytes()

    def _run(self) -> None:
        reported_drops = 0
        unflushed = 0
        last_t_us = 0
        out = self._file
        try:
            while True:
                item = self._queue.get()
                if item is _STOP:
                    break
                type_id, payload = cast(tuple[int, object], item)
                values = _PACKERS[type_id](payload)
                last_t_us = int(values[0])
                out.write(self._record(type_id, values))
                self._written += 1
                if self._dropped != reported_drops:
                    reported_drops = self._dropped
                    out.write(self._record(fmt.DROPPED.type_id, (last_t_us, reported_drops)))
                unflushed += 1
                if unflushed >= FLUSH_RECORDS and self._queue.empty():
                    # Caught up: hand the buffer to the OS, so a crash of the process loses at
                    # most the last FLUSH_RECORDS records, and a reader can follow the flight.
                    out.flush()
                    unflushed = 0
            out.write(self._record(fmt.DROPPED.type_id, (last_t_us, self._dropped)))
        except BaseException as exc:  # kept for close(): a logging failure must not kill flight
            self._error = exc
        finally:
            out.close()
