"""Run a command in a network namespace of its own whose loopback carries multicast.

NatNet streams by multicast. On a host's real network the group would be joined on its real
interface; in a fresh namespace only loopback exists, so the emulated Motive server and the
libmotioncapture client meet there and nothing leaves the machine.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence

SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"


def _unshare() -> list[str]:
    # root makes a network namespace directly; anyone else through a user namespace
    return ["unshare", "--net"] if os.geteuid() == 0 else ["unshare", "--user", "--map-root-user",
                                                           "--net"]  # fmt: skip


def why_unavailable() -> str:
    """'' when loopback-multicast namespaces can be made here, else the reason."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs unshare (util-linux) and ip (iproute2)"
    probe = subprocess.run([*_unshare(), "sh", "-c", SETUP], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot make a network namespace here: {probe.stderr.strip()}"
    return ""


def run_in_netns(
    cmd: Sequence[str], timeout_s: float, cwd: str | None = None
) -> subprocess.CompletedProcess[str]:
    script = SETUP + ' && exec "$@"'
    return subprocess.run(
        [*_unshare(), "sh", "-c", script, "netns", *cmd],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=cwd,
    )
