"""The mocap recording format, its writer and ReplayMocap.

A recording is a UTF-8 CSV file, one row per rigid body per mocap frame, oldest capture first:

    # ultraswarm-mocap v1
    t_us,sysid,n,e,d,qw,qx,qy,qz
    1000000,1,0.012000,-0.503000,-1.001000,1.0000000,0.0000000,0.0000000,0.0000000

t_us: capture time, integer microseconds (sim time, or any monotonic clock of the recorder).
sysid: the vehicle's MAVLink system id (1..250).
n, e, d: position in arena NED, metres.
qw, qx, qy, qz: attitude quaternion mapping body FRD into NED, scalar first.
Lines starting with '#' are comments; the header row is required.
"""

from __future__ import annotations

import csv
import heapq
import io
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

import numpy as np

from sitl.mocap.sample import MocapSample
from sitl.sensors import validate

FORMAT_LINE = "# ultraswarm-mocap v1"
COLUMNS = ("t_us", "sysid", "n", "e", "d", "qw", "qx", "qy", "qz")


class MocapCsvWriter:
    """Writes samples in the recording format, to a path or an open text stream."""

    def __init__(self, target: str | Path | TextIO) -> None:
        if isinstance(target, str | Path):
            self._stream: TextIO = open(target, "w", encoding="utf-8", newline="")  # noqa: SIM115
            self._owned = True
        else:
            self._stream = target
            self._owned = False
        self._stream.write(FORMAT_LINE + "\n" + ",".join(COLUMNS) + "\n")

    def write(self, sample: MocapSample) -> None:
        p, q = sample.pos_ned_m, sample.q_ned_frd
        # Micrometres and 1e-7 in the quaternion: below any mocap system's resolution.
        self._stream.write(
            f"{sample.capture_t_us},{sample.sysid},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},"
            f"{q[0]:.7f},{q[1]:.7f},{q[2]:.7f},{q[3]:.7f}\n"
        )

    def write_all(self, samples: Iterable[MocapSample]) -> None:
        for s in samples:
            self.write(s)

    def flush(self) -> None:
        self._stream.flush()

    def close(self) -> None:
        if self._owned:
            self._stream.close()
        else:
            self._stream.flush()

    def __enter__(self) -> MocapCsvWriter:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def read_mocap_csv(source: str | Path | TextIO) -> list[MocapSample]:
    """All samples of a recording, in file order. A malformed file raises ValueError naming the
    line; captures must not go back in time."""
    if isinstance(source, str | Path):
        with open(source, encoding="utf-8", newline="") as f:
            return read_mocap_csv(io.StringIO(f.read()))
    name = getattr(source, "name", "<stream>")
    rows = ((i, line) for i, line in enumerate(source, start=1) if line.strip() and line[0] != "#")
    header = next(rows, None)
    if header is None or tuple(c.strip() for c in header[1].strip().split(",")) != COLUMNS:
        raise ValueError(f"{name}: missing header row {','.join(COLUMNS)}")
    samples: list[MocapSample] = []
    last_t = -1
    for lineno, line in rows:
        try:
            sample = parse_row(line)
        except ValueError as exc:
            raise ValueError(f"{name}:{lineno}: {exc}") from exc
        if sample.capture_t_us < last_t:
            raise ValueError(f"{name}:{lineno}: t_us {sample.capture_t_us} goes back from {last_t}")
        last_t = sample.capture_t_us
        samples.append(sample)
    return samples


def parse_row(line: str) -> MocapSample:
    """One data row of the format (t_us,sysid,n,e,d,qw,qx,qy,qz) as a sample; ValueError if
    malformed."""
    fields = next(csv.reader([line.strip()]), [])
    if len(fields) != len(COLUMNS):
        raise ValueError(f"expected {len(COLUMNS)} fields, got {len(fields)}")
    t_us, sysid = int(fields[0]), int(fields[1])
    values = [validate.finite(c, float(v)) for c, v in zip(COLUMNS[2:], fields[2:], strict=True)]
    return MocapSample(sysid, t_us, np.array(values[0:3]), np.array(values[3:7]))


class ReplayMocap:
    """A MocapSource playing a recording: a sample captured at t is delivered at
    t + time_offset_us + latency_s, with capture_t_us shifted by time_offset_us (so a recording
    can start at any point of a run's clock, e.g. the wall clock of the arena)."""

    def __init__(
        self, path: str | Path | TextIO, latency_s: float = 0.0, time_offset_us: int = 0
    ) -> None:
        self._init(read_mocap_csv(path), latency_s, time_offset_us)

    @classmethod
    def from_samples(
        cls, samples: Iterable[MocapSample], latency_s: float = 0.0, time_offset_us: int = 0
    ) -> ReplayMocap:
        self = cls.__new__(cls)
        self._init(list(samples), latency_s, time_offset_us)
        return self

    def _init(self, samples: list[MocapSample], latency_s: float, time_offset_us: int) -> None:
        latency_us = round(validate.non_negative("latency_s", latency_s) * 1e6)
        if not isinstance(time_offset_us, int):
            raise ValueError(f"time_offset_us must be an int, got {time_offset_us!r}")
        self._queue: list[tuple[int, int, MocapSample]] = []
        for order, s in enumerate(samples):
            t = s.capture_t_us + time_offset_us
            if t < 0:
                raise ValueError(f"time_offset_us {time_offset_us} moves a capture before 0")
            shifted = MocapSample(s.sysid, t, s.pos_ned_m, s.q_ned_frd)
            self._queue.append((t + latency_us, order, shifted))
        heapq.heapify(self._queue)
        self.first_capture_t_us = min((q[2].capture_t_us for q in self._queue), default=None)
        self._last_poll_us: int | None = None

    @property
    def remaining(self) -> int:
        """Samples not delivered yet."""
        return len(self._queue)

    def poll(self, t_us: int) -> list[MocapSample]:
        t_us = validate.integer("t_us", t_us)
        if self._last_poll_us is not None and t_us < self._last_poll_us:
            raise ValueError(f"t_us {t_us} is before the last poll {self._last_poll_us}")
        self._last_poll_us = t_us
        out = []
        while self._queue and self._queue[0][0] <= t_us:
            out.append(heapq.heappop(self._queue)[2])
        return out
