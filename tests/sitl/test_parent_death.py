"""A SITL child started with die_with_parent() ends when its parent is killed (Linux)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from sitl.parent_death import die_with_parent

pytestmark = [
    pytest.mark.sitl,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's"),
]

# The parent starts a long sleeper with the preexec, prints the sleeper's pid and waits.
PARENT = """
import subprocess, sys, time
from sitl.parent_death import die_with_parent
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                         preexec_fn=die_with_parent())
print(child.pid, flush=True)
time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rpartition(")")[2].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_child_ends_when_its_parent_is_killed() -> None:
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        assert _alive(child)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10.0
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), "the child outlived its parent"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_without_the_preexec_the_child_outlives_its_parent() -> None:
    """The control: the same parent without die_with_parent() leaves its child running."""
    script = PARENT.replace("preexec_fn=die_with_parent()", "preexec_fn=None")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    child = int(parent.stdout.readline())
    try:
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        time.sleep(0.5)
        assert _alive(child)
    finally:
        if _alive(child):
            os.kill(child, signal.SIGKILL)


def test_preexec_is_a_callable_on_linux() -> None:
    assert callable(die_with_parent())
