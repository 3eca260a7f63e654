"""The UltraSwarm dialect: ids, generation, round trips, and the C side."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import pymavlink
import pytest

import dialect
from dialect import generate, mavlink

pytestmark = pytest.mark.contract

OUR_MESSAGES = {
    "US_NEIGHBOR_LIST": 43100,
    "US_FLOCK_STATUS": 43101,
    "US_FLOCK_PARAMS": 43102,
    "US_HAL_FRAME": 43103,
}
NEIGHBORS_PER_MESSAGE = 8
ALL_XML_DIR = Path(pymavlink.__file__).parent / "dialects" / "v20"


def _ids_in(xml_dir: Path, tag_pattern: str) -> dict[int, str]:
    found: dict[int, str] = {}
    for path in xml_dir.glob("*.xml"):
        for m in re.finditer(tag_pattern, path.read_text()):
            found[int(m.group(1))] = f"{path.name}:{m.group(2)}"
    return found


def test_message_ids_collide_with_nothing_in_all_xml() -> None:
    # MAVProxy parses with all.xml by default; all.xml includes every dialect shipped here.
    theirs = _ids_in(ALL_XML_DIR, r'<message id="(\d+)" name="(\w+)"')
    for name, msg_id in OUR_MESSAGES.items():
        assert mavlink.mavlink_map[msg_id].msgname == name
        assert msg_id not in theirs, f"{name} id {msg_id} is taken by {theirs[msg_id]}"


def test_command_ids_collide_with_nothing_in_all_xml() -> None:
    theirs = _ids_in(ALL_XML_DIR, r'<entry value="(\d+)" name="(MAV_CMD_\w+)"')
    assert mavlink.MAV_CMD_US_FLOCK_OFFSET not in theirs


def test_every_field_with_a_unit_says_so() -> None:
    # Fields that carry a physical quantity must have units= (the names below are unitless).
    unitless = {
        "seq",
        "part_index",
        "part_count",
        "count",
        "sysid",
        "flags",
        "frame",
        "sensors",
        "version",
        "target_system",
        "target_component",
        "neighbors_seen",
        "neighbors_stale",
        "reference",
        "leader_sysid",
        "lost_frames",
        "separation_weight",
        "alignment_weight",
        "cohesion_weight",
        "offset_weight",
    }
    for msg_id in OUR_MESSAGES.values():
        cls = mavlink.mavlink_map[msg_id]
        for field_name in cls.fieldnames:
            unit = cls.fieldunits_by_name.get(field_name, "")
            assert unit or field_name in unitless, f"{cls.msgname}.{field_name} has no units"


def test_generated_module_is_fresh() -> None:
    assert generate.GENERATED_PY.read_text() == generate.generate_python_source(), (
        "dialect/generated/ultraswarm.py is stale: run `python -m dialect.generate`"
    )


def _round_trip(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    sender, receiver = dialect.codec(7, 1), dialect.codec(1, 1)
    data = msg.pack(sender)
    parsed = receiver.parse_buffer(data)
    assert parsed is not None and len(parsed) == 1
    out = parsed[0]
    assert out.get_type() == msg.get_type()
    assert (out.get_srcSystem(), out.get_srcComponent()) == (7, 1)
    return out


def _assert_same_fields(a: mavlink.MAVLink_message, b: mavlink.MAVLink_message) -> None:
    for name in a.get_fieldnames():
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, list):
            assert len(va) == len(vb)
            for x, y in zip(va, vb, strict=True):
                assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-6), name
        elif isinstance(va, float):
            assert (math.isnan(va) and math.isnan(vb)) or va == pytest.approx(vb, rel=1e-6), name
        else:
            assert va == vb, name


def _neighbor_list(count: int, fill: float) -> mavlink.MAVLink_us_neighbor_list_message:
    n = NEIGHBORS_PER_MESSAGE
    return mavlink.MAVLink_us_neighbor_list_message(
        time_usec=2**64 - 1,
        seq=65535,
        part_index=1,
        part_count=2,
        count=count,
        sysid=[250 - i if i < count else 0 for i in range(n)],
        x=[fill] * n,
        y=[-6.0] * n,
        z=[-5.999] * n,
        vx=[3.05] * n,
        vy=[-3.05] * n,
        vz=[0.0] * n,
        yaw=[18000, -18000, 0, 1, -1, 9000, -9000, 17999],
        age=[65535, 0, 1, 2, 3, 4, 5, 6],
        flags=[15, 0, 1, 2, 4, 8, 3, 7],
    )


@pytest.mark.parametrize("count", [0, 1, NEIGHBORS_PER_MESSAGE])
def test_neighbor_list_round_trips(count: int) -> None:
    msg = _neighbor_list(count, 6.0)
    _assert_same_fields(msg, _round_trip(msg))


def test_neighbor_list_carries_nan_for_unknown_velocity() -> None:
    msg = _neighbor_list(3, float("nan"))
    _assert_same_fields(msg, _round_trip(msg))


def test_neighbor_list_fits_one_mavlink2_payload() -> None:
    cls = mavlink.MAVLink_us_neighbor_list_message
    assert mavlink.mavlink_map[cls.id].unpacker.size == 253  # <= 255, 8 neighbours


def test_flock_status_round_trips_with_nan_nearest() -> None:
    msg = mavlink.MAVLink_us_flock_status_message(
        123456789,
        float("nan"),
        1.0,
        -2.0,
        -1.5,
        0.5,
        -0.5,
        0.0,
        0.3,
        -0.3,
        0.1,
        65535,
        16,
        3,
        mavlink.US_FLOCK_REFERENCE_LEADER,
        4,
    )
    _assert_same_fields(msg, _round_trip(msg))


def test_flock_params_and_hal_frame_round_trip() -> None:
    params = mavlink.MAVLink_us_flock_params_message(1.5, 1.0, 0.5, 1.0, 1.2, 4.0, 1.0, 0.5, 0, 0)
    _assert_same_fields(params, _round_trip(params))
    hal = mavlink.MAVLink_us_hal_frame_message(
        2**40, 2**32 - 1, 226.8, 239.1, 7.4, 4.9, mavlink.US_HAL_SENSORS_IMU, 1
    )
    _assert_same_fields(hal, _round_trip(hal))


def test_flock_offset_command_round_trips_in_command_long() -> None:
    msg = mavlink.MAVLink_command_long_message(
        3,
        1,
        mavlink.MAV_CMD_US_FLOCK_OFFSET,
        0,
        mavlink.US_FLOCK_REFERENCE_CENTROID,
        0,
        mavlink.US_FLOCK_YAW_POLICY_FIXED,
        90.0,
        1.5,
        -1.5,
        -0.5,
    )
    _assert_same_fields(msg, _round_trip(msg))


def test_corrupted_packet_is_rejected() -> None:
    data = bytearray(_neighbor_list(2, 1.0).pack(dialect.codec(7, 1)))
    data[20] ^= 0xFF
    receiver = dialect.codec(1, 1)
    parsed = receiver.parse_buffer(bytes(data)) or []
    assert not [m for m in parsed if m.get_type() == "US_NEIGHBOR_LIST"]


C_PROGRAM = r"""
#include <stdio.h>
#include <string.h>
#include "ultraswarm/mavlink.h"

int main(void) {
    mavlink_us_neighbor_list_t out = {0}, in;
    mavlink_message_t msg, parsed;
    mavlink_status_t status;
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    out.time_usec = 123456789ULL; out.seq = 42; out.part_index = 0; out.part_count = 1;
    out.count = 8;
    for (int i = 0; i < 8; i++) {
        out.sysid[i] = (uint8_t)(i + 1); out.x[i] = 0.5f * i; out.y[i] = -0.25f * i;
        out.z[i] = -1.5f; out.vx[i] = 0.1f; out.vy[i] = 0.2f; out.vz[i] = 0.3f;
        out.yaw[i] = (int16_t)(1000 * i); out.age[i] = (uint16_t)(7 + i); out.flags[i] = 7;
    }
    mavlink_msg_us_neighbor_list_encode(9, 1, &msg, &out);
    uint16_t len = mavlink_msg_to_send_buffer(buf, &msg);
    int got = 0;
    for (uint16_t i = 0; i < len; i++)
        if (mavlink_parse_char(MAVLINK_COMM_0, buf[i], &parsed, &status)) got = 1;
    if (!got || parsed.msgid != MAVLINK_MSG_ID_US_NEIGHBOR_LIST) return 2;
    mavlink_msg_us_neighbor_list_decode(&parsed, &in);
    if (memcmp(&in, &out, sizeof in) != 0) return 3;
    printf("%u %u\n", (unsigned)len, (unsigned)MAVLINK_MSG_ID_US_NEIGHBOR_LIST_LEN);
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_c_headers_build_and_round_trip(tmp_path: Path) -> None:
    include = tmp_path / "include"
    generate.generate_c_headers(include)
    src = tmp_path / "neighbors.c"
    src.write_text(C_PROGRAM)
    exe = tmp_path / "neighbors"
    subprocess.run(
        [
            "gcc",
            "-std=c11",
            "-Wall",
            "-Werror",
            "-Wno-address-of-packed-member",
            "-I",
            str(include),
            str(src),
            "-o",
            str(exe),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    result = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    packet_len, payload_len = map(int, result.stdout.split())
    assert payload_len == 253
    assert packet_len == 253 + 12  # MAVLink 2 header (10) + checksum (2), unsigned


SIGNING_KEY = bytes(range(32))
SIGNING_T0 = 400_000_000_000  # 10 us units since 2015-01-01
HOURS_AHEAD_10US = 3 * 3600 * 100_000


def _signer(codec, key: bytes, timestamp: int, link_id: int = 1):
    codec.signing.secret_key = key
    codec.signing.sign_outgoing = True
    codec.signing.link_id = link_id
    codec.signing.timestamp = timestamp
    return codec


def _genuine_after_forged(module) -> int:
    """Feed one forged packet (wrong key, timestamp hours ahead, same stream as the genuine
    sender) and then ten genuine signed packets to a receiver built from `module`; how many of
    the ten it accepts."""
    null = type("Null", (), {"write": lambda self, _b: None})()
    receiver = module.MAVLink(null, srcSystem=1, srcComponent=1)
    receiver.robust_parsing = True
    receiver.signing.secret_key = SIGNING_KEY
    receiver.signing.timestamp = SIGNING_T0
    forger = _signer(
        module.MAVLink(null, srcSystem=245, srcComponent=190),
        bytes(32 * [9]),
        SIGNING_T0 + HOURS_AHEAD_10US,
    )
    genuine = _signer(
        module.MAVLink(null, srcSystem=245, srcComponent=190), SIGNING_KEY, SIGNING_T0
    )
    forged = forger.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(forger)
    assert [m.get_type() for m in receiver.parse_buffer(forged) or []] == ["BAD_DATA"]
    accepted = 0
    for i in range(10):
        data = genuine.command_long_encode(1, 1, 512, i, 148, 0, 0, 0, 0, 0, 0).pack(genuine)
        accepted += sum(m.get_type() == "COMMAND_LONG" for m in receiver.parse_buffer(data) or [])
    return accepted


def test_forged_timestamp_locks_out_stock_pymavlink_but_not_our_dialect() -> None:
    from pymavlink.dialects.v20 import common as stock

    # The defect exists in what mavgen makes (so this test can tell the two apart) ...
    assert _genuine_after_forged(stock) == 0
    # ... and not in our generated module: the signature is verified before anything is stored.
    assert _genuine_after_forged(mavlink) == 10


def test_signature_fix_refuses_mavgen_output_it_does_not_recognise() -> None:
    with pytest.raises(RuntimeError, match="check_signature"):
        generate.verify_signature_first("import hashlib\n")


def test_replayed_and_old_signed_packets_are_still_refused() -> None:
    receiver = _signer(dialect.codec(1, 1), SIGNING_KEY, SIGNING_T0)
    receiver.signing.sign_outgoing = False
    sender = _signer(dialect.codec(245, 190), SIGNING_KEY, SIGNING_T0 + 10)
    first = sender.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(sender)
    assert [m.get_type() for m in receiver.parse_buffer(first) or []] == ["COMMAND_LONG"]
    assert [m.get_type() for m in receiver.parse_buffer(first) or []] == ["BAD_DATA"]  # replay
    stale = _signer(dialect.codec(246, 190), SIGNING_KEY, SIGNING_T0 - 7_000_000)
    old = stale.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(stale)
    assert [m.get_type() for m in receiver.parse_buffer(old) or []] == ["BAD_DATA"]  # > 1 min old
