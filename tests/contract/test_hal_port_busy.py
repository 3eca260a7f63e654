"""The SITL HAL refuses a port already in use, naming it (it used to share it through
SO_REUSEADDR, and two worlds then took each other's frames)."""

from __future__ import annotations

import socket

import pytest

from autopilot.hal.udp_lockstep import UdpLockstepHal

pytestmark = pytest.mark.contract


def test_a_busy_hal_port_is_refused_with_its_name() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        with pytest.raises(OSError, match=f"HAL port 127.0.0.1:{port}: Address already in use"):
            UdpLockstepHal("127.0.0.1", port, sysid=1)


def test_a_hal_that_shares_with_reuseaddr_is_refused_too() -> None:
    """The old HAL's way of binding (SO_REUSEADDR) does not let a new HAL in beside it."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as old:
        old.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        old.bind(("127.0.0.1", 0))
        with pytest.raises(OSError, match="HAL port"):
            UdpLockstepHal("127.0.0.1", old.getsockname()[1], sysid=1)


def test_a_free_hal_port_binds_and_closes() -> None:
    hal = UdpLockstepHal("127.0.0.1", 0, sysid=1)
    assert hal.fileno() >= 0
    hal.close()
