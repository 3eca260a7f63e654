"""Reading a flight log back: per-record-type numpy structured arrays, built from the header."""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.flightlog import format as fmt


class FlightLogError(ValueError):
    """Not a flight log, or a damaged header."""


@dataclass
class FlightLog:
    """A flight log in memory.

    records: record type name -> structured array (fields as in the header; t_us int64). Every
        type the header declares is present, empty when none was written.
    params: parameter values at the start of the flight.
    header: the whole JSON header (record types, metadata).
    dropped: records the writer dropped (the last "dropped" record's total).
    truncated_bytes: bytes of an incomplete last record (a file cut short, e.g. by a crash).
    """

    records: dict[str, np.ndarray]
    params: dict[str, float]
    header: dict[str, Any]
    dropped: int = 0
    truncated_bytes: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.records[name]

    def events(self) -> list[tuple[int, int, str]]:
        """(t_us, severity, text) of every event, in order."""
        ev = self.records["event"]
        return [(int(t), int(s), x.decode("utf-8", "replace")) for t, s, x in
                zip(ev["t_us"], ev["severity"], ev["text"], strict=True)]  # fmt: skip

    def params_at(self, t_us: int) -> dict[str, float]:
        """Parameter values in force at t_us (start values updated by changes up to t_us)."""
        values = dict(self.params)
        changes = self.records["param"]
        for t, name, value in zip(changes["t_us"], changes["name"], changes["value"], strict=True):
            if t <= t_us:
                values[name.decode("ascii")] = float(value)
        return values


def read_flight_log(path: Path | str) -> FlightLog:
    """Read a whole flight log. Raises FlightLogError when the file is not one."""
    data = Path(path).read_bytes()
    if data[: len(fmt.MAGIC)] != fmt.MAGIC:
        raise FlightLogError(f"{path}: not an UltraSwarm flight log (bad magic)")
    pos = len(fmt.MAGIC)
    if len(data) < pos + 4:
        raise FlightLogError(f"{path}: header length missing")
    (header_len,) = struct.unpack_from("<I", data, pos)
    pos += 4
    try:
        header = json.loads(data[pos : pos + header_len].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FlightLogError(f"{path}: damaged header: {exc}") from None
    pos += header_len
    if header.get("format") != fmt.FORMAT_NAME:
        raise FlightLogError(f"{path}: format {header.get('format')!r} is not ours")
    types: dict[int, tuple[str, np.dtype]] = {}
    for rt in header["record_types"]:
        dtype = fmt.dtype_from_fields(rt["fields"])
        if dtype.itemsize != rt["size"]:
            raise FlightLogError(f"{path}: record type {rt['name']} size mismatch")
        types[int(rt["id"])] = (rt["name"], dtype)

    chunks: dict[int, list[memoryview]] = {tid: [] for tid in types}
    view = memoryview(data)
    end = len(data)
    truncated = 0
    while pos < end:
        tid = data[pos]
        if tid not in types:
            raise FlightLogError(f"{path}: unknown record type {tid} at byte {pos}")
        size = types[tid][1].itemsize
        if pos + 1 + size > end:
            truncated = end - pos
            break
        chunks[tid].append(view[pos + 1 : pos + 1 + size])
        pos += 1 + size
    records = {
        name: np.frombuffer(b"".join(chunks[tid]), dtype=dtype).copy()
        for tid, (name, dtype) in types.items()
    }
    dropped_rec = records.get("dropped")
    dropped = int(dropped_rec["total"][-1]) if dropped_rec is not None and len(dropped_rec) else 0
    return FlightLog(
        records=records,
        params=dict(header.get("params", {})),
        header=header,
        dropped=dropped,
        truncated_bytes=truncated,
        meta=dict(header.get("meta", {})),
    )
