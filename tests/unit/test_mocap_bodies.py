"""The bodies file and the body monitor: the arena frame, and what is never relayed as good."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.mocap.bodies import BodiesError, BodyMonitor, parse_bodies
from sitl.mocap.natnet import frame_of_data, model_definitions, server_info

pytestmark = pytest.mark.unit

MOTIVE_Y_UP = """
[frame]
north = "x"
east = "z"
down = "-y"
origin = [100.0, 0.0, -50.0]
units = "mm"
latency_ms = 5.0
[checks]
max_speed_mps = 5.0
settle_frames = 3
[[body]]
name = "heli1"
sysid = 1
[[body]]
name = "heli2"
sysid = 7
"""


def test_frame_maps_mocap_axes_units_and_origin_to_arena_ned() -> None:
    cfg = parse_bodies(MOTIVE_Y_UP)
    # 1 m up (Y) and 2 m along Z (east) from the origin, in millimetres
    pos, q = cfg.frame.to_ned(np.array([100.0, 1000.0, 1950.0]), np.array([0, 0, 0, 1.0]))
    assert pos == pytest.approx([0.0, 2.0, -1.0])
    assert q == pytest.approx([1.0, 0.0, 0.0, 0.0])
    # a yaw of +30 deg (nose from north to east) is a rotation about -Y in Motive's frame
    half = math.radians(30) / 2
    _, q = cfg.frame.to_ned(np.zeros(3), np.array([0.0, -math.sin(half), 0.0, math.cos(half)]))
    assert q == pytest.approx([math.cos(half), 0.0, 0.0, math.sin(half)])
    p_ned, q_ned = np.array([1.0, -2.0, -0.5]), np.array([0.9, 0.1, -0.3, 0.3])
    q_ned /= np.linalg.norm(q_ned)
    back = cfg.frame.to_ned(*cfg.frame.from_ned(p_ned, q_ned))
    assert back[0] == pytest.approx(p_ned) and back[1] == pytest.approx(q_ned)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('east = "z"', 'east = "-z"'), "left-handed"),
        (('east = "z"', 'east = "x"'), "three different axes"),
        (('units = "mm"', 'units = "ft"'), "units"),
        (("sysid = 7", "sysid = 1"), "two bodies"),
        (("sysid = 7", "sysid = 251"), "not in 1..250"),
        (("max_speed_mps = 5.0", "max_speed_mps = -1"), "positive"),
        (("[checks]", "[check]"), "unknown section"),
    ],
)
def test_bad_bodies_files_get_a_clear_error(edit: tuple[str, str], message: str) -> None:
    with pytest.raises(BodiesError, match=message):
        parse_bodies(MOTIVE_Y_UP.replace(*edit), "b.toml")


def pose(n: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([100.0 + n * 1000.0, 1000.0, -50.0]), np.array([0.0, 0.0, 0.0, 1.0])


def test_monitor_flags_missing_renamed_and_jumping_bodies_and_never_relays_them() -> None:
    mon = BodyMonitor(parse_bodies(MOTIVE_Y_UP))
    out = mon.frame(10_000, {"heli1": pose(0.0), "heli2": pose(1.0)})
    assert [(s.sysid, s.capture_t_us) for s in out] == [(1, 5_000), (7, 5_000)]  # minus latency
    # heli2 renamed in the mocap software: its old name is missing, the new one unknown
    out = mon.frame(20_000, {"heli1": pose(0.01), "heli2 copy": pose(1.0)})
    assert [s.sysid for s in out] == [1]
    assert mon.stats["heli2"].missing == 1 and mon.unknown == {"heli2 copy": 1}
    # heli1 jumps 1 m in 10 ms (more than 5 m/s x 10 ms + 5 cm): flagged, then held for
    # settle_frames steady frames
    assert mon.frame(30_000, {"heli1": pose(1.01)}) == []
    assert mon.stats["heli1"].jumps == 1
    for k in range(3):
        assert mon.frame(40_000 + 10_000 * k, {"heli1": pose(1.01 + 0.001 * k)}) == []
    (good,) = mon.frame(70_000, {"heli1": pose(1.014)})
    assert good.sysid == 1 and good.pos_ned_m[0] == pytest.approx(1.014)
    whats = [(name, what) for _t, name, what in mon.events]
    assert ("heli2", "missing") in whats and ("heli2 copy", "unknown body") in whats
    assert ("heli1", "jump") in whats and whats[-1] == ("heli1", "good")
    assert mon.stats["heli1"].good == 3 and mon.stats["heli1"].settling == 3


def test_natnet_packets_have_the_documented_layout() -> None:
    info = server_info((3, 1), 1511, "239.255.42.99")
    assert info[:4] == bytes((1, 0, 0x17, 1))  # NAT_SERVERINFO, 279 payload bytes
    assert info[4 + 256 + 4 : 4 + 256 + 6] == bytes((3, 1))  # NatNet version
    assert info[-5:] == bytes((1, 239, 255, 42, 99))  # multicast, its group
    modeldef = model_definitions((3, 1), [(1, "heli1")])
    assert modeldef[4:12] == bytes((1, 0, 0, 0, 1, 0, 0, 0)) and b"heli1\0" in modeldef
    frame = frame_of_data((3, 1), 5, [], 1000, 1500)
    assert frame[:2] == bytes((7, 0)) and len(frame) == 4 + 12 + 4 + 16 + 8 + 8 + 24 + 6
    with pytest.raises(ValueError, match="NatNet version"):
        server_info((4, 1), 1511, "239.255.42.99")
