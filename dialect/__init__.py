"""The one import point for the UltraSwarm MAVLink dialect (development.xml + ultraswarm.xml).

    from dialect import mavlink          # the generated module: messages, enums, MAVLink codec
    codec = dialect.codec(sysid, compid) # a packer/parser not tied to any file or socket

The dialect is chosen here, by import, never through pymavlink's MAVLINK_DIALECT environment
variable, so every part of UltraSwarm speaks exactly the same message set.
"""

from __future__ import annotations

from typing import Any

from dialect.generated import ultraswarm as mavlink

__all__ = ["codec", "mavlink", "mavutil_connection", "signing_timestamp_10us"]

SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01T00:00:00Z, MAVLink 2 signing's epoch


def signing_timestamp_10us(unix_s: float) -> int:
    """A Unix time as a MAVLink 2 signing timestamp: 10 us units since 2015-01-01 UTC."""
    return max(int((unix_s - SIGNING_EPOCH_UNIX_S) * 100_000), 0)


class _NullFile:
    """Sink for a codec that only packs into bytes."""

    def write(self, _buf: bytes) -> None:
        pass


def codec(source_system: int, source_component: int) -> mavlink.MAVLink:
    """A MAVLink 2 packer/parser with this identity. `pack`/`*_encode` give messages, `parse_buffer`
    parses bytes; nothing is written anywhere."""
    mav = mavlink.MAVLink(_NullFile(), srcSystem=source_system, srcComponent=source_component)
    mav.robust_parsing = True
    return mav


def mavutil_connection(
    device: str, source_system: int, source_component: int, **kwargs: Any
) -> Any:
    """pymavlink's mavutil connection (udpin:, udpout:, tcp:, serial, tlog files …) that speaks
    this dialect instead of the one selected by pymavlink's environment."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        device, source_system=source_system, source_component=source_component, **kwargs
    )
    conn.mav = mavlink.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    return conn
