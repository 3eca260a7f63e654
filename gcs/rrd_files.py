"""Recordings that survive their writer: verify an .rrd, repair one whose writer was killed, and
find a session folder's recordings that were left open.

A recording is complete when rerun wrote its footer (the chunk manifest), which happens on a
clean close. A GCS killed with SIGKILL cannot write it: the data flushed so far is on disk, but
`rerun rrd verify` fails. `rerun rrd migrate` rewrites such a file with its footer, keeping every
store in it (the data and the blueprint); `repair` runs it, verifies the result and keeps the
original only if the repair fails.

Open marker: while a SessionRecorder writes X.rrd, X.rrd.open holds its process id and is
removed on close. A marker whose process is gone names a recording whose writer died: the next
GCS started on that folder repairs it (`repair_left_open`) and says so.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

OPEN_SUFFIX = ".open"
_TIMEOUT_S = 300.0


class RrdError(RuntimeError):
    """A recording that could not be verified or repaired (the reason says why)."""


def rerun_binary() -> str:
    """The rerun CLI: the running venv's own first, else the one on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.is_file() else shutil.which("rerun")
    if found is None:
        raise RrdError("the rerun CLI is not installed (rerun-sdk)")
    return found


def _rerun(*args: str) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(
            [rerun_binary(), *args], capture_output=True, text=True, timeout=_TIMEOUT_S
        )
    except subprocess.TimeoutExpired as exc:
        raise RrdError(f"rerun {args[0]} {args[1]} took more than {_TIMEOUT_S:g} s") from exc


def verify(rrd_path: str | Path) -> str:
    """'' when `rerun rrd verify` accepts the file, else its complaint."""
    path = Path(rrd_path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    done = _rerun("rrd", "verify", str(path))
    if done.returncode == 0:
        return ""
    lines = [ln.strip() for ln in (done.stderr + done.stdout).splitlines() if ln.strip()]
    # rerun names the file in each complaint; its first run on a machine prints a welcome
    # banner before them (on stderr too), so the first line is not the complaint.
    naming = [ln for ln in lines if str(path) in ln]
    if naming:
        return naming[0]
    return lines[-1] if lines else f"rerun rrd verify exited {done.returncode}"


def repair(rrd_path: str | Path) -> str:
    """Make rrd_path a complete recording in place; what was done ('' when it already was).

    RrdError when rerun cannot repair it (the original is then left as it was)."""
    path = Path(rrd_path)
    problem = verify(path)
    if not problem:
        return ""
    backup = path.with_suffix(".backup.rrd")  # where `rerun rrd migrate` keeps the original
    if backup.exists():
        raise RrdError(f"{path}: {backup.name} is in the way; move it and repair again")
    done = _rerun("rrd", "migrate", str(path))
    still = verify(path) if done.returncode == 0 and path.is_file() else "migrate failed"
    if still:
        if backup.is_file():
            backup.replace(path)
        tail = (done.stderr + done.stdout).strip().splitlines()[-1:]
        raise RrdError(f"{path}: not repaired ({still}) {' '.join(tail)}".strip())
    backup.unlink(missing_ok=True)
    return f"{path}: repaired ({problem.rstrip('.')}; footer written, rrd verify passes)"


def open_marker(rrd_path: str | Path) -> Path:
    path = Path(rrd_path)
    return path.with_name(path.name + OPEN_SUFFIX)


def mark_open(rrd_path: str | Path) -> Path:
    marker = open_marker(rrd_path)
    marker.write_text(f"{os.getpid()}\n")
    return marker


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process: alive
    return True


def left_open(folder: str | Path) -> list[Path]:
    """Recordings in folder whose writer died before closing them (its marker remains)."""
    out = []
    for marker in sorted(Path(folder).glob(f"*.rrd{OPEN_SUFFIX}")):
        try:
            pid = int(marker.read_text().strip() or "0")
        except (OSError, ValueError):
            pid = 0
        if pid <= 0 or not _alive(pid):
            out.append(marker.with_name(marker.name.removesuffix(OPEN_SUFFIX)))
    return out


def repair_left_open(folder: str | Path) -> list[str]:
    """Repair every recording left open in folder; one line per recording saying what was done.
    A recording that cannot be repaired is reported and its marker kept (tried again next time)."""
    said = []
    for rrd in left_open(folder):
        marker = open_marker(rrd)
        if not rrd.is_file():
            marker.unlink(missing_ok=True)
            continue
        try:
            said.append(repair(rrd) or f"{rrd}: was complete (its writer ended after the footer)")
        except RrdError as exc:
            said.append(str(exc))
            continue
        marker.unlink(missing_ok=True)
    return said
