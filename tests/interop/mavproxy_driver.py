"""Drive the real MAVProxy (mavproxy.py from the venv) as a subprocess, through its command line.

MAVProxy reads commands with `input()` when it is not started with --non-interactive
(MAVProxy/mavproxy.py `input_loop`, MAVProxy/modules/lib/rline.py `input`), so a pipe on its stdin
is a scriptable console: each `command()` is one line typed at the `MAV>` prompt. Its stdout is
collected line by line for the tests to search.

Only the modules an operator would use here are loaded (`--default-modules`): link, mode, arm,
cmdlong (takeoff, velocity, long), wp, param, misc (`land`). `--no-state` keeps MAVProxy from
writing logs or state directories into the working tree.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
MODULES = "link,mode,arm,cmdlong,wp,param,misc"


class MavproxyConsole:
    """One MAVProxy process on `udpin:127.0.0.1:<port>`; use as a context manager."""

    def __init__(self, port: int, workdir: Path) -> None:
        self.port = port
        self.workdir = workdir
        self._lines: list[str] = []
        self._lock = threading.Lock()
        self._proc: subprocess.Popen[str] | None = None
        self._reader: threading.Thread | None = None

    def __enter__(self) -> MavproxyConsole:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._proc = subprocess.Popen(
            [
                sys.executable,
                str(MAVPROXY),
                f"--master=udpin:127.0.0.1:{self.port}",
                "--no-state",
                f"--default-modules={MODULES}",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=self.workdir,
            env=env,
            start_new_session=True,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        return self

    def __exit__(self, *exc: object) -> None:
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            try:
                self.command("exit")
                proc.wait(timeout=5)
            except (subprocess.TimeoutExpired, BrokenPipeError, OSError):
                os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
        if self._reader is not None:
            self._reader.join(timeout=5)
        (self.workdir / "mavproxy.out").write_text(self.output())

    def _read(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        for line in self._proc.stdout:
            with self._lock:
                self._lines.append(line.rstrip("\n"))

    def command(self, line: str) -> None:
        """Type one line at MAVProxy's prompt."""
        assert self._proc is not None and self._proc.stdin is not None
        if self._proc.poll() is not None:
            raise AssertionError(f"MAVProxy exited ({self._proc.returncode}):\n{self.output()}")
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()

    def output(self) -> str:
        with self._lock:
            return "\n".join(self._lines)

    def mark(self) -> int:
        """Position in the output, to search only what comes after it."""
        with self._lock:
            return len(self._lines)

    def wait_output(self, pattern: str, timeout_wall_s: float, after: int = 0) -> re.Match[str]:
        """First match of regex `pattern` in the output lines after `after`; AssertionError with
        MAVProxy's output when it does not appear within `timeout_wall_s`."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_wall_s
        while time.monotonic() < deadline:
            with self._lock:
                lines = self._lines[after:]
            for line in lines:
                m = rx.search(line)
                if m:
                    return m
            time.sleep(0.05)
        tail = "\n".join(self.output().splitlines()[-40:])
        raise AssertionError(f"MAVProxy never printed /{pattern}/ in {timeout_wall_s:g} s:\n{tail}")
