"""Session logging: every message the GCS receives or sends goes to a tlog and a rerun recording,
written by one background thread so logging never blocks flying.

tlog: pymavlink's format — for each packet an 8-byte big-endian timestamp (microseconds since the
Unix epoch, the GCS's wall clock) followed by the raw MAVLink packet; `mavutil.mavlink_connection`
reads it. Flushed every `flush_period_s` (default 1 s), so a GCS killed mid-flight loses at most
about that much; the rerun stream is flushed on the same beat.

The rerun side is `RerunTelemetry.log_message`, the same function the tlog converter uses.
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


class SessionRecorder:
    """Queue + writer thread for a tlog and (optionally) a rerun recording.

    record(msg, outgoing) is what the Fleet calls; it never blocks: when the queue is full the
    message is dropped and counted in `dropped` (the tlog would rather lose a packet than the
    vehicle lose its GCS). wall_clock_s: seconds since the epoch, injectable for tests."""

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
        self.monotonic_s = monotonic_s
        self._queue: queue.Queue[tuple[int, Any] | None] = queue.Queue(maxsize=queue_max)
        self.dropped = 0
        self.written = 0
        self.errors: list[str] = []
        self._tlog: BinaryIO | None = None
        if self.tlog_path is not None:
            self.tlog_path.parent.mkdir(parents=True, exist_ok=True)
            self._tlog = open(self.tlog_path, "wb")  # noqa: SIM115 - held for the session
        self._rerun = None
        self._rec = None
        if self.rrd_path is not None:
            from gcs.rerun_telemetry import RerunTelemetry

            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
            self._rec = open_recording(self.rrd_path, recording_id)
            self._rerun = RerunTelemetry(self._rec, gcs_sysid)
        self._thread = threading.Thread(target=self._run, name="gcs-logger", daemon=True)
        self._thread.start()

    def record(self, msg: Any, outgoing: bool = False) -> None:
        """Queue one packed/parsed message for both logs (outgoing: sent by us)."""
        t_us = int(self.wall_clock_s() * 1e6)
        try:
            self._queue.put_nowait((t_us, msg))
        except queue.Full:
            self.dropped += 1

    def _write(self, t_us: int, msg: Any) -> None:
        if self._tlog is not None:
            self._tlog.write(tlog_record(t_us, bytes(msg.get_msgbuf())))
        if self._rerun is not None:
            self._rerun.log_message(msg)
        self.written += 1

    def _flush(self) -> None:
        if self._tlog is not None:
            self._tlog.flush()
        if self._rec is not None:
            self._rec.flush(timeout_sec=self.flush_period_s)

    def _run(self) -> None:
        next_flush = self.monotonic_s() + self.flush_period_s
        while True:
            try:
                item = self._queue.get(timeout=self.flush_period_s / 4)
            except queue.Empty:
                item = ()  # type: ignore[assignment]
            if item is None:
                break
            if item:
                try:
                    self._write(*item)
                except Exception as exc:  # a bad message must not end the session's logging
                    self.errors.append(f"{type(exc).__name__}: {exc}")
            if self.monotonic_s() >= next_flush:
                self._flush()
                next_flush = self.monotonic_s() + self.flush_period_s
        self._flush()

    def close(self, timeout_s: float = 30.0) -> None:
        """Write everything queued, flush and close both files."""
        if not self._thread.is_alive():
            return
        self._queue.put(None)
        self._thread.join(timeout=timeout_s)
        if self._tlog is not None:
            self._tlog.close()
        if self._rec is not None:
            self._rec.flush(timeout_sec=timeout_s)
            self._rec.disconnect()

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
