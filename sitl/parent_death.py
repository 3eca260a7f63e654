"""Child processes that end with the process that started them.

An interrupted run (the world SIGKILLed, a test runner stopped hard) used to leave its autopilot
and firmware processes running, orphaned, holding their ports. On Linux the kernel can signal a
child when its parent dies (prctl PR_SET_PDEATHSIG); elsewhere there is no such request and the
children are on their own, as before.

    subprocess.Popen(cmd, preexec_fn=die_with_parent())
"""

from __future__ import annotations

import ctypes
import functools
import os
import signal
import sys
from collections.abc import Callable

PR_SET_PDEATHSIG = 1  # linux/prctl.h
# SIGTERM, not SIGKILL: an autopilot closes its flight log and sockets on SIGTERM.
DEATH_SIGNAL = signal.SIGTERM
# Loaded here, in the parent: between fork and exec a child should only make the call.
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def die_with_parent() -> Callable[[], None] | None:
    """A Popen preexec_fn (or a worker pool's initializer: it pickles) that makes the process it
    runs in receive SIGTERM when this process dies; None where the platform cannot (Popen and
    the pools take None as nothing to run)."""
    if _LIBC is None:
        return None
    return functools.partial(_die_with, os.getpid())


def _die_with(parent: int) -> None:
    assert _LIBC is not None
    if _LIBC.prctl(PR_SET_PDEATHSIG, int(DEATH_SIGNAL), 0, 0, 0) != 0:
        os._exit(127)  # the request failed: refuse to run a child that could be orphaned
    if os.getppid() != parent:  # the parent died before the request was made
        os._exit(127)
