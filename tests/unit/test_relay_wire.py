"""The relay's own MAVLink framing gives the very bytes pymavlink's pack() gives, for the relay's
two messages: random contents, NaN covariance, empty neighbour lists (trailing-zero truncation),
sequence numbers through their wrap; and the dialect's parser reads them back."""

from __future__ import annotations

import numpy as np
import pytest

import dialect
from dialect import mavlink
from sitl.mocap import RELAY_COMPID, RELAY_SYSID, wire

pytestmark = pytest.mark.unit


def pymavlink_bytes(msg: mavlink.MAVLink_message, seq: int) -> bytes:
    mav = dialect.codec(RELAY_SYSID, RELAY_COMPID)
    mav.seq = seq
    return msg.pack(mav)


@pytest.mark.parametrize("seed", range(5))
def test_att_pos_mocap_bytes_match_pymavlink(seed):
    rng = np.random.default_rng(seed)
    for seq in (0, 1, 254, 255):
        q = rng.normal(size=4).tolist()
        x, y, z = rng.normal(size=3).tolist()
        cov = [float("nan")] + [0.0] * 20 if seed % 2 else rng.normal(size=21).tolist()
        t = int(rng.integers(0, 2**40))
        want = pymavlink_bytes(mavlink.MAVLink_att_pos_mocap_message(t, q, x, y, z, cov), seq)
        got = wire.att_pos_mocap(seq, RELAY_SYSID, RELAY_COMPID, t, q, x, y, z, cov)
        assert got == want


@pytest.mark.parametrize("count", [0, 1, 5, 8])
def test_us_neighbor_list_bytes_match_pymavlink(count):
    rng = np.random.default_rng(count)
    for seq in (0, 77, 255):
        cols: list[list] = [rng.integers(1, 251, 8).tolist()]
        cols += [rng.normal(size=8).tolist() for _ in range(6)]
        cols += [rng.integers(-18000, 18001, 8).tolist(), rng.integers(0, 65536, 8).tolist()]
        cols += [rng.integers(0, 16, 8).tolist()]
        cols = [c[:count] + [0] * (8 - count) for c in cols]  # unused entries are zero
        t, frame_seq = int(rng.integers(0, 2**40)), int(rng.integers(0, 65536))
        sysid, x, y, z, vx, vy, vz, yaw, age, flags = cols
        msg = mavlink.MAVLink_us_neighbor_list_message(
            t, frame_seq, 0, 1, count, sysid, x, y, z, vx, vy, vz, yaw, age, flags
        )
        want = pymavlink_bytes(msg, seq)
        got = wire.us_neighbor_list(seq, RELAY_SYSID, RELAY_COMPID, t, frame_seq, 0, 1, count, cols)
        assert got == want
        parsed = dialect.codec(1, 1).parse_buffer(got)
        assert parsed is not None and parsed[0].get_type() == "US_NEIGHBOR_LIST"
        fields = parsed[0].to_dict()
        assert fields["count"] == count and parsed[0].get_seq() == seq


def test_an_all_zero_payload_keeps_one_byte():
    msg = mavlink.MAVLink_att_pos_mocap_message(0, [0.0] * 4, 0.0, 0.0, 0.0, [0.0] * 21)
    got = wire.att_pos_mocap(3, RELAY_SYSID, RELAY_COMPID, 0, [0.0] * 4, 0.0, 0.0, 0.0, [0.0] * 21)
    assert got == pymavlink_bytes(msg, 3)
    assert got[1] == 1  # payload length
