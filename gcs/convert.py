"""tlog -> rerun .rrd, through the same `RerunTelemetry.log_message` the live logger uses."""

from __future__ import annotations

from pathlib import Path

from dialect import mavutil_connection
from gcs.identity import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from gcs.telemetry_log import open_recording


def convert_tlog(
    tlog_path: str | Path,
    rrd_path: str | Path,
    *,
    gcs_sysid: int = GCS_SYSTEM_ID,
    recording_id: str | None = None,
) -> int:
    """Replay every message of a tlog into a new recording at rrd_path; the number of messages.

    Raises FileNotFoundError if the tlog does not exist, ValueError if it holds no MAVLink."""
    from gcs.rerun_telemetry import RerunTelemetry

    src = Path(tlog_path)
    if not src.is_file():
        raise FileNotFoundError(f"{src}: no such tlog")
    conn = mavutil_connection(str(src), GCS_SYSTEM_ID, GCS_COMPONENT_ID)
    rec = open_recording(rrd_path, recording_id)
    telemetry = RerunTelemetry(rec, gcs_sysid)
    count = 0
    try:
        while True:
            msg = conn.recv_msg()
            if msg is None:
                break
            if msg.get_type() == "BAD_DATA":
                continue
            telemetry.log_message(msg)
            count += 1
    finally:
        conn.close()
        telemetry.flush()
        rec.flush(timeout_sec=60.0)
        rec.disconnect()
    if count == 0:
        raise ValueError(f"{src}: no MAVLink messages found")
    return count
