"""dialect.fast_parse gives what pymavlink's parse_buffer gives, message for message."""

from __future__ import annotations

import math
import random

import pytest

import dialect
from dialect import mavlink
from dialect.fast_parse import parse

pytestmark = pytest.mark.unit


def _packets(rng: random.Random) -> list[bytes]:
    """One packet of each kind the autopilot hears most (HAL, mocap, neighbours, GCS), fields
    random, plus a string message and a message with char and array fields."""
    mav = dialect.codec(rng.randint(1, 250), rng.randint(0, 255))
    f = [rng.uniform(-1e3, 1e3) for _ in range(30)]
    a, b, c, d, e, g, h, i, j, k, m, n, o = f[:13]
    eight = f[:8]
    msgs = [
        mav.hil_sensor_encode(rng.getrandbits(63), a, b, c, d, e, g, h, i, j, k, m, n, o, 0x3F, 0),
        mav.distance_sensor_encode(5, 3, 600, rng.randint(0, 700), 1, 0, 25, 0),
        mav.us_hal_frame_encode(rng.getrandbits(40), 7, a, b, c, math.nan, 0x1F, 1),
        mav.att_pos_mocap_encode(rng.getrandbits(50), f[:4], f[4], f[5], f[6], f[7:28]),
        mav.us_neighbor_list_encode(
            9,
            3,
            0,
            1,
            2,
            [1, 2, 0, 0, 0, 0, 0, 0],
            eight,
            eight,
            eight,
            eight,
            eight,
            eight,
            [10] * 8,
            [3] * 8,
            [1] * 8,
        ),
        mav.heartbeat_encode(6, 8, 0, 0, 4),
        mav.command_long_encode(1, 1, 400, 0, *f[:7]),
        mav.statustext_encode(6, b"Takeoff complete"),
        mav.param_value_encode(b"EKF_FORM", 1.0, 9, 40, 3),
        mav.hil_actuator_controls_encode(5, f[:16], 128, 1),
    ]
    out = []
    for msg in msgs:
        out.append(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def _same(fast: list, slow: list) -> None:
    assert [m.get_type() for m in fast] == [m.get_type() for m in slow]
    for a, b in zip(fast, slow, strict=True):
        if a.get_type() == "BAD_DATA":
            assert a.data == b.data and a.reason == b.reason
            continue
        assert str(a.to_dict()) == str(b.to_dict())  # str: NaN equals NaN
        assert vars(a._header) == vars(b._header)
        assert (a.get_msgbuf(), a._payload, a._crc, a._signed) == (
            b.get_msgbuf(),
            b._payload,
            b._crc,
            b._signed,
        )


@pytest.mark.parametrize("seed", range(20))
def test_bursts_parse_as_pymavlink_parses_them(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = random.Random(seed)
    packets = _packets(rng)
    burst = b"".join(rng.sample(packets, rng.randint(1, len(packets))))
    fast_mav, slow_mav = dialect.codec(1, 1), dialect.codec(1, 1)

    def refuse(_data: bytes) -> None:
        pytest.fail("good packets fell back to pymavlink")

    monkeypatch.setattr(fast_mav, "parse_buffer", refuse)
    _same(parse(fast_mav, burst), slow_mav.parse_buffer(burst) or [])
    assert fast_mav.total_packets_received == slow_mav.total_packets_received
    assert fast_mav.total_bytes_received == slow_mav.total_bytes_received


@pytest.mark.parametrize("seed", range(20))
def test_damaged_and_partial_data_falls_back_to_pymavlink(seed: int) -> None:
    """A flipped byte (bad CRC or length), a cut packet, garbage before: the same messages, the
    same BAD_DATA, and a packet cut across two datagrams completes as pymavlink completes it."""
    rng = random.Random(seed)
    burst = bytearray(b"".join(_packets(rng)))
    kind = seed % 3
    if kind == 0:
        burst[rng.randrange(len(burst))] ^= 1 << rng.randrange(8)
    elif kind == 1:
        burst = bytearray(b"\x01\x02garbage") + burst
    cut = rng.randrange(1, len(burst))
    fast_mav, slow_mav = dialect.codec(1, 1), dialect.codec(1, 1)
    for part in (bytes(burst[:cut]), bytes(burst[cut:])):
        _same(parse(fast_mav, part), slow_mav.parse_buffer(part) or [])


def test_signed_packets_and_signing_codecs_go_to_pymavlink() -> None:
    key = bytes(range(32))
    sender = dialect.codec(2, 1)
    sender.signing.secret_key = key
    sender.signing.sign_outgoing = True
    sender.signing.timestamp = 1000
    data = sender.heartbeat_encode(6, 8, 0, 0, 4).pack(sender)
    plain = dialect.codec(1, 1)
    # Unsigned codec: pymavlink decodes a signed packet without checking it.
    _same(parse(plain, data), dialect.codec(1, 1).parse_buffer(data) or [])
    keyed = dialect.codec(1, 1)
    keyed.signing.secret_key = key
    (msg,) = parse(keyed, data)
    assert msg._signed and keyed.signing.goodsig_count == 1


def test_mavlink1_goes_to_pymavlink() -> None:
    mav = dialect.codec(3, 1)
    data = mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav, force_mavlink1=True)
    _same(parse(dialect.codec(1, 1), data), dialect.codec(1, 1).parse_buffer(data) or [])
    assert data[0] == mavlink.PROTOCOL_MARKER_V1
