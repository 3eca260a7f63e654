"""Session logging: every message the GCS receives or sends goes to a tlog and a rerun recording,
written by one background thread so logging never blocks flying.

tlog: pymavlink's format — for each packet an 8-byte big-endian timestamp (microseconds since the
Unix epoch, the GCS's wall clock) followed by the raw MAVLink packet; `mavutil.mavlink_connection`
reads it. Flushed every `flush_period_s` (default 1 s), so a GCS killed mid-flight loses at most
about that much; the rerun stream is flushed on the same beat.

The rerun side is `RerunTelemetry.log_message`, the same function the tlog converter uses. While
the .rrd is written, X.rrd.open beside it holds our pid (gcs/rrd_files.py): a GCS killed before
close leaves it, and the next GCS on that folder repairs the recording.
"""

from __future__ import annotations

import queue
import struct
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from gcs.identity import GCS_SYSTEM_ID
from gcs.rrd_files import mark_open

_TLOG_STAMP = struct.Struct(">Q")
APPLICATION_ID = "ultraswarm_gcs"


def tlog_record(t_us: int, packet: bytes) -> bytes:
    """One tlog record: 8-byte big-endian microsecond stamp + the packet bytes."""
    if t_us < 0:
        raise ValueError(f"tlog time {t_us} us is negative")
    return _TLOG_STAMP.pack(t_us) + packet


def open_recording(rrd_path: str | Path, recording_id: str | None = None) -> Any:
    """A rerun RecordingStream streaming to rrd_path. log_time / log_tick are off so a recording's
    content depends only on the messages logged (what lets the converter equal the live log)."""
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or str(uuid.uuid4()))
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(str(rrd_path))
    return rec


class _Writer:
    """One queue and one thread draining it into `write`, with `flush` every period."""

    def __init__(
        self,
        name: str,
        write: Callable[[int, Any], None],
        flush: Callable[[], None],
        period_s: float,
        queue_max: int,
        monotonic_s: Callable[[], float],
    ) -> None:
        self.write, self.flush, self.period_s, self.monotonic_s = (
            write,
            flush,
            period_s,
            monotonic_s,
        )
        self.queue: queue.Queue[tuple[int, Any] | None] = queue.Queue(maxsize=queue_max)
        self.dropped = 0
        self.written = 0
        self.errors: list[str] = []
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def offer(self, item: tuple[int, Any]) -> None:
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _run(self) -> None:
        next_flush = self.monotonic_s() + self.period_s
        while True:
            try:
                item = self.queue.get(timeout=self.period_s / 4)
            except queue.Empty:
                item = ()  # type: ignore[assignment]
            if item is None:
                break
            if item:
                try:
                    self.write(*item)
                    self.written += 1
                except Exception as exc:  # a bad message must not end the session's logging
                    self.errors.append(f"{type(exc).__name__}: {exc}")
            if self.monotonic_s() >= next_flush:
                self.flush()
                next_flush = self.monotonic_s() + self.period_s
        self.flush()

    def close(self, timeout_s: float) -> None:
        if self.thread.is_alive():
            self.queue.put(None)
            self.thread.join(timeout=timeout_s)


class SessionRecorder:
    """A tlog writer and a rerun writer, each with its own queue and thread.

    record(msg, outgoing) is what the Fleet calls; it never blocks. The two writers are apart so
    the tlog — the complete record, from which `convert_tlog` can always rebuild the .rrd — never
    waits for the slower rerun encoding: when a queue is full the message is dropped from that
    log only and counted (`tlog_dropped`, `rerun_dropped`). wall_clock_s: seconds since the
    epoch for tlog stamps, injectable for tests."""

    def __init__(
        self,
        tlog_path: str | Path | None,
        rrd_path: str | Path | None = None,
        *,
        gcs_sysid: int = GCS_SYSTEM_ID,
        flush_period_s: float = 1.0,
        queue_max: int = 200_000,
        wall_clock_s: Callable[[], float] = time.time,
        monotonic_s: Callable[[], float] = time.monotonic,
        recording_id: str | None = None,
    ) -> None:
        if tlog_path is None and rrd_path is None:
            raise ValueError("a SessionRecorder needs a tlog path, an rrd path or both")
        if flush_period_s <= 0:
            raise ValueError(f"flush_period_s {flush_period_s} must be positive")
        self.tlog_path = Path(tlog_path) if tlog_path is not None else None
        self.rrd_path = Path(rrd_path) if rrd_path is not None else None
        self.flush_period_s = flush_period_s
        self.wall_clock_s = wall_clock_s
        self._tlog: BinaryIO | None = None
        self._tlog_writer: _Writer | None = None
        self._rerun_writer: _Writer | None = None
        self._rec = None
        if self.tlog_path is not None:
            self.tlog_path.parent.mkdir(parents=True, exist_ok=True)
            self._tlog = open(self.tlog_path, "wb")  # noqa: SIM115 - held for the session
            self._tlog_writer = _Writer(
                "gcs-tlog",
                self._write_tlog,
                self._tlog.flush,
                flush_period_s,
                queue_max,
                monotonic_s,
            )
        self._open_marker: Path | None = None
        if self.rrd_path is not None:
            from gcs.rerun_telemetry import RerunTelemetry

            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
            # Removed when closed: a marker left behind names a recording to repair.
            self._open_marker = mark_open(self.rrd_path)
            self._rec = open_recording(self.rrd_path, recording_id)
            self._rerun = RerunTelemetry(self._rec, gcs_sysid)
            self._rerun_writer = _Writer(
                "gcs-rerun",
                lambda _t, msg: self._rerun.log_message(msg),
                self._flush_rerun,
                flush_period_s,
                queue_max,
                monotonic_s,
            )

    def _write_tlog(self, t_us: int, msg: Any) -> None:
        assert self._tlog is not None
        self._tlog.write(tlog_record(t_us, bytes(msg.get_msgbuf())))

    def _flush_rerun(self) -> None:
        self._rerun.flush()
        assert self._rec is not None
        self._rec.flush(timeout_sec=self.flush_period_s)

    def record(self, msg: Any, outgoing: bool = False) -> None:
        """Queue one message (parsed, or packed by us when outgoing) for both logs."""
        item = (int(self.wall_clock_s() * 1e6), msg)
        for writer in (self._tlog_writer, self._rerun_writer):
            if writer is not None:
                writer.offer(item)

    def _writers(self) -> list[_Writer]:
        return [w for w in (self._tlog_writer, self._rerun_writer) if w is not None]

    @property
    def tlog_dropped(self) -> int:
        return self._tlog_writer.dropped if self._tlog_writer else 0

    @property
    def rerun_dropped(self) -> int:
        return self._rerun_writer.dropped if self._rerun_writer else 0

    @property
    def dropped(self) -> int:
        """Messages missing from at least one of the logs."""
        return max((w.dropped for w in self._writers()), default=0)

    @property
    def written(self) -> int:
        """Messages written to every log kept (the slower writer's count)."""
        return min((w.written for w in self._writers()), default=0)

    @property
    def errors(self) -> list[str]:
        return [e for w in self._writers() for e in w.errors]

    def close(self, timeout_s: float = 60.0) -> None:
        """Write everything queued, flush and close both files."""
        for w in self._writers():
            w.close(timeout_s)
        if self._tlog is not None and not self._tlog.closed:
            self._tlog.close()
        if self._rec is not None:
            self._rec.flush(timeout_sec=timeout_s)
            self._rec.disconnect()  # writes the footer: the recording is complete
            self._rec = None
        if self._open_marker is not None:
            self._open_marker.unlink(missing_ok=True)
            self._open_marker = None

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
