"""The truth log of a SITL run: what really flew, beside what the autopilots believed.

Format (version 1), one file `truth.bin` per run:

    line 1   b"ULTRASWARM-TRUTH 1\\n"
    line 2   one JSON object + "\\n": {"columns": [...], "physics_hz", "frame_hz", "scenario",
             "vehicles": {sysid: {"airframe": ..., "variation": {...}}}}
    then     records of len(columns) little-endian float64, one per vehicle per HAL frame

Columns (SI, arena NED, FRD body, quaternion [w, x, y, z] FRD->NED): t_us, sysid, n, e, d,
vn, ve, vd, qw, qx, qy, qz, p, q, r, ax, ay, az (specific force, body), rotor_upper_radps,
rotor_lower_radps, motor_upper, motor_lower, servo_roll, servo_pitch (the actuator frame applied
from this instant), armed, on_ground, power_w.

Events (crashes, autopilot failures, run start and end) go to `events.jsonl` beside it, one JSON
object per line. Both files are flushed at least once per simulated second, so a run that dies
loses at most that.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from autopilot.hal import ActuatorFrame
from sitl.airframe import (
    TRUTH_ROW_ACCEL,
    TRUTH_ROW_ON_GROUND,
    TRUTH_ROW_POS,
    TRUTH_ROW_POWER,
    TRUTH_ROW_ROTOR,
)
from sitl.truth import TruthState

MAGIC = b"ULTRASWARM-TRUTH 1\n"
COLUMNS = (
    "t_us",
    "sysid",
    "n",
    "e",
    "d",
    "vn",
    "ve",
    "vd",
    "qw",
    "qx",
    "qy",
    "qz",
    "p",
    "q",
    "r",
    "ax",
    "ay",
    "az",
    "rotor_upper_radps",
    "rotor_lower_radps",
    "motor_upper",
    "motor_lower",
    "servo_roll",
    "servo_pitch",
    "armed",
    "on_ground",
    "power_w",
)
FLUSH_EVERY_US = 1_000_000


class TruthLogWriter:
    def __init__(self, directory: Path, header: dict[str, Any]) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.path = directory / "truth.bin"
        self.events_path = directory / "events.jsonl"
        self._file: BinaryIO = self.path.open("wb")
        self._events = self.events_path.open("w")
        self._file.write(MAGIC)
        self._file.write(json.dumps({"columns": COLUMNS, **header}).encode() + b"\n")
        self._rows: list[np.ndarray] = []
        self._last_flush_us = 0

    def record(self, sysid: int, s: TruthState, act: ActuatorFrame) -> None:
        row = np.empty(len(COLUMNS))
        row[0:2] = (s.t_us, sysid)
        row[2:5] = s.pos_ned_m
        row[5:8] = s.vel_ned_mps
        row[8:12] = s.q_ned_frd
        row[12:15] = s.omega_frd_radps
        row[15:18] = s.accel_frd_mps2
        row[18:20] = s.rotor_speed_radps
        row[20:24] = (act.motor_upper, act.motor_lower, act.servo_roll, act.servo_pitch)
        row[24:27] = (float(act.armed), float(s.on_ground), s.power_w)
        self._rows.append(row)
        if s.t_us - self._last_flush_us >= FLUSH_EVERY_US:
            self.flush()
            self._last_flush_us = s.t_us

    def record_rows(
        self,
        t_us: int,
        sysids: Sequence[int],
        rows: np.ndarray,
        acts: Sequence[ActuatorFrame],
    ) -> None:
        """record() for a whole flock at t_us: truth rows as sitl.airframe lays them out, shape
        (N, TRUTH_ROW_LEN), one per sysid, and the actuator frames applied from now on."""
        n = len(sysids)
        table = np.empty((n, len(COLUMNS)))
        table[:, 0] = t_us
        table[:, 1] = sysids
        table[:, 2:18] = rows[:, TRUTH_ROW_POS : TRUTH_ROW_ACCEL + 3]
        table[:, 18:20] = rows[:, TRUTH_ROW_ROTOR : TRUTH_ROW_ROTOR + 2]
        table[:, 20:25] = [
            (a.motor_upper, a.motor_lower, a.servo_roll, a.servo_pitch, float(a.armed))
            for a in acts
        ]
        table[:, 25] = rows[:, TRUTH_ROW_ON_GROUND]
        table[:, 26] = rows[:, TRUTH_ROW_POWER]
        self._rows.extend(table)
        if t_us - self._last_flush_us >= FLUSH_EVERY_US:
            self.flush()
            self._last_flush_us = t_us

    def event(self, record: dict[str, Any]) -> None:
        self._events.write(json.dumps(record) + "\n")
        self._events.flush()

    def flush(self) -> None:
        if self._rows:
            self._file.write(np.asarray(self._rows, dtype="<f8").tobytes())
            self._rows.clear()
        self._file.flush()

    def close(self) -> None:
        self.flush()
        self._file.close()
        self._events.close()


def read_truth_log(path: Path) -> tuple[dict[str, Any], dict[int, dict[str, np.ndarray]]]:
    """(header, {sysid: {column: array}}) from a truth.bin file (or its run directory)."""
    path = Path(path)
    if path.is_dir():
        path = path / "truth.bin"
    with path.open("rb") as f:
        if f.readline() != MAGIC:
            raise ValueError(f"{path}: not an UltraSwarm truth log (version 1)")
        header = json.loads(f.readline())
        raw = f.read()
    columns = header["columns"]
    record_bytes = 8 * len(columns)
    usable = len(raw) // record_bytes * record_bytes  # a run killed mid-write: drop the tail
    table = np.frombuffer(raw[:usable], dtype="<f8").reshape(-1, len(columns))
    out: dict[int, dict[str, np.ndarray]] = {}
    for sysid in np.unique(table[:, 1]).astype(int):
        rows = table[table[:, 1] == sysid]
        out[int(sysid)] = {c: rows[:, i] for i, c in enumerate(columns)}
    return header, out


def read_events(path: Path) -> list[dict[str, Any]]:
    path = Path(path)
    if path.is_dir():
        path = path / "events.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
