"""MAVLink 2 framing of the tracking relay's two messages with precompiled structs.

The relay sends ATT_POS_MOCAP at 100 Hz and US_NEIGHBOR_LIST at 30 Hz to every vehicle; building
a pymavlink message object and packing it costs tens of microseconds, most of it object set-up.
These functions write the same bytes directly: the dialect's own payload struct and CRC extra,
MAVLink 2 trailing-zero truncation, the header and the CRC-16/MCRF4XX of the dialect's x25crc.
Unsigned only (the relay's links are not signed). tests/unit/test_relay_wire.py checks them
byte for byte against pymavlink's pack().
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from dialect import mavlink

# The dialect's C implementation of CRC-16/MCRF4XX when it has one (its x25crc wraps it).
_mcrf4xx = getattr(mavlink, "mcrf4xx", None)
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_MOCAP = mavlink.MAVLink_att_pos_mocap_message
_NEIGHBORS = mavlink.MAVLink_us_neighbor_list_message
MOCAP_PAYLOAD = _MOCAP.unpacker
NEIGHBORS_PAYLOAD = _NEIGHBORS.unpacker
_MOCAP_CRC_EXTRA = bytes([_MOCAP.crc_extra])
_NEIGHBORS_CRC_EXTRA = bytes([_NEIGHBORS.crc_extra])


def frame(
    msgid: int, crc_extra: bytes, payload: bytes, seq: int, src_system: int, src_component: int
) -> bytes:
    """A MAVLink 2 packet (unsigned): header, payload without its trailing zero bytes (at least
    one byte is kept, as pymavlink does), CRC over all but the magic plus the CRC extra byte."""
    body = payload.rstrip(b"\0") or payload[:1]
    header = _HEADER.pack(
        253, len(body), 0, 0, seq, src_system, src_component, msgid & 0xFFFF, msgid >> 16
    )
    checked = header[1:] + body + crc_extra
    if _mcrf4xx is not None:
        return header + body + _CRC.pack(_mcrf4xx(checked, 0xFFFF))
    return header + body + _CRC.pack(mavlink.x25crc(checked).crc)


def att_pos_mocap(
    seq: int,
    src_system: int,
    src_component: int,
    time_usec: int,
    q: Sequence[float],
    x: float,
    y: float,
    z: float,
    covariance: Sequence[float],
) -> bytes:
    """ATT_POS_MOCAP as pymavlink's MAVLink_att_pos_mocap_message(...).pack(mav) would give it
    for a codec with this seq and identity."""
    payload = MOCAP_PAYLOAD.pack(time_usec, *q, x, y, z, *covariance)
    return frame(_MOCAP.id, _MOCAP_CRC_EXTRA, payload, seq, src_system, src_component)


def us_neighbor_list(
    seq: int,
    src_system: int,
    src_component: int,
    time_usec: int,
    frame_seq: int,
    part_index: int,
    part_count: int,
    count: int,
    columns: Sequence[Sequence[float]],
) -> bytes:
    """US_NEIGHBOR_LIST; columns are the ten 8-element arrays in dialect order: sysid, x, y, z,
    vx, vy, vz, yaw, age, flags."""
    sysid, x, y, z, vx, vy, vz, yaw, age, flags = columns
    payload = NEIGHBORS_PAYLOAD.pack(
        time_usec, *x, *y, *z, *vx, *vy, *vz, frame_seq, *yaw, *age, part_index, part_count,
        count, *sysid, *flags,
    )  # fmt: skip
    return frame(_NEIGHBORS.id, _NEIGHBORS_CRC_EXTRA, payload, seq, src_system, src_component)
