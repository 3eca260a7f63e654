"""Parsing whole datagrams of MAVLink 2 packets without pymavlink's byte-stream machine.

pymavlink's parse_buffer feeds its state machine packet by packet and decodes each through a
generic routine (header unpacks, per-field reordering loops): tens of microseconds a packet,
the largest share of an autopilot's CPU at its HAL and mocap rates (issue 12). `parse()` walks
a buffer of complete unsigned MAVLink 2 packets itself: header and CRC extra checked, the
payload unpacked by the message's own struct and its fields put in constructor order by a plan
made once per message type, and the message object made as pymavlink's decode makes it (the
same fields, header, _msgbuf, _payload, _crc), with the codec's counters kept. Anything else
goes to the codec's own parse_buffer from the first byte it does not take: a partial packet
already buffered, MAVLink 1, a signed packet or a codec with a signing key (signature checks),
a CRC or length that does not add up (pymavlink makes its BAD_DATA), an unknown id.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from dialect.generated import ultraswarm as mavlink

_HEADER = struct.Struct("<BBBBBBBHB")
_HEADER_LEN = 10
_CRC_LEN = 2
_MARKER_V2 = mavlink.PROTOCOL_MARKER_V2
# The dialect's C CRC-16/MCRF4XX when it has one (what its x25crc wraps), else x25crc itself.
_mcrf4xx = getattr(mavlink, "mcrf4xx", None)


def _crc16(buf: bytes) -> int:
    return _mcrf4xx(buf, 0xFFFF) if _mcrf4xx is not None else mavlink.x25crc(buf).crc


# Per message id: (message class, payload size, CRC extra byte, fields from the unpacked tuple).
_Plan = tuple[Any, int, bytes, Callable[[tuple[Any, ...]], list[Any]]]
_plans: dict[int, _Plan | None] = {}


def _fields(msgtype: Any) -> Callable[[tuple[Any, ...]], list[Any]]:
    """The unpacked payload (wire order) -> constructor arguments, as pymavlink's decode puts
    them: fields in declaration order, arrays as lists, char arrays as bytes without their
    trailing NULs."""
    starts, offset = [], 0
    for length in msgtype.lengths:
        starts.append(offset)
        offset += length
    picks = [(starts[order], msgtype.lengths[order]) for order in msgtype.orders]
    if all(length == 1 for _s, length in picks) and "char" not in msgtype.fieldtypes:
        index = [start for start, _len in picks]
        return lambda t: [t[i] for i in index]

    def fields(t: tuple[Any, ...]) -> list[Any]:
        out: list[Any] = []
        for start, length in picks:
            field = t[start]
            if isinstance(field, bytes):
                out.append(field.rstrip(b"\x00"))
            else:
                out.append(field if length == 1 else list(t[start : start + length]))
        return out

    return fields


def _plan(msgid: int) -> _Plan | None:
    if msgid not in _plans:
        msgtype = mavlink.mavlink_map.get(msgid)
        _plans[msgid] = (
            None
            if msgtype is None
            else (msgtype, msgtype.unpacker.size, bytes([msgtype.crc_extra]), _fields(msgtype))
        )
    return _plans[msgid]


def parse(mav: mavlink.MAVLink, data: bytes) -> list[mavlink.MAVLink_message]:
    """Every message in data, as `mav.parse_buffer(data) or []` gives them (BAD_DATA included)."""
    if mav.buf_len() or mav.signing.secret_key is not None or mav.callback is not None:
        return mav.parse_buffer(data) or []
    out: list[mavlink.MAVLink_message] = []
    i, end = 0, len(data)
    while i + _HEADER_LEN + _CRC_LEN <= end and data[i] == _MARKER_V2:
        _m, mlen, incompat, compat, seq, src, comp, id_low, id_high = _HEADER.unpack_from(data, i)
        stop = i + _HEADER_LEN + mlen + _CRC_LEN
        plan = _plan(id_low | id_high << 16) if incompat == 0 and stop <= end else None
        if plan is None:
            break
        msgtype, size, crc_extra, fields = plan
        crc = data[stop - 2] | data[stop - 1] << 8
        if mlen > size or _crc16(data[i + 1 : stop - 2] + crc_extra) != crc:
            break
        payload = data[i + _HEADER_LEN : stop - 2]
        msg = msgtype(*fields(msgtype.unpacker.unpack(payload + bytes(size - mlen))))
        msgbuf = bytearray(data[i:stop])
        msg._signed = False
        msg._msgbuf = msgbuf
        msg._payload = msgbuf[6:-2]
        msg._crc = crc
        msg._header = mavlink.MAVLink_header(msgtype.id, incompat, compat, mlen, seq, src, comp)
        out.append(msg)
        i = stop
    mav.total_bytes_received += i
    mav.total_packets_received += len(out)
    if i < end:
        out += mav.parse_buffer(data[i:] if i else data) or []
    return out
