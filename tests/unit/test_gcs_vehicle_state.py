"""Vehicle state from MAVLink messages, modes, wait conditions, status table, keys."""

from __future__ import annotations

import pytest

import dialect
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from flightcore.modes import FlightMode
from gcs.conditions import parse_condition
from gcs.links import pack_message
from gcs.manual_keys import Sticks, apply_key
from gcs.modes import MODE_NAMES, custom_mode_from_name, mode_name_from_custom_mode
from gcs.status_table import format_table
from gcs.vehicle_state import SequenceTracker, VehicleState

pytestmark = pytest.mark.unit


def _wire(msgs: list) -> list:
    """Pack with a vehicle's codec and parse back, as the GCS sees them (seq numbers set)."""
    tx, rx = dialect.codec(7, 1), dialect.codec(246, 191)
    out = []
    for m in msgs:
        out += rx.parse_buffer(pack_message(tx, m)) or []
    return out


def test_gcs_knows_exactly_the_vehicles_modes() -> None:
    # The GCS keeps its own table (it never imports the autopilot): it must agree with the
    # vehicle's, name for name and number for number.
    assert set(MODE_NAMES) == {m.name for m in FlightMode}


@pytest.mark.parametrize("mode", list(FlightMode), ids=lambda m: m.name)
def test_custom_mode_layout_matches_the_vehicle(mode: FlightMode) -> None:
    main, sub = mode.value
    custom = custom_mode_from_name(mode.name.lower())
    assert custom == mode.custom_mode == main << 16 | sub << 24
    assert mode_name_from_custom_mode(custom) == mode.name


def test_auto_ready_reads_as_hold_and_unknown_is_named() -> None:
    assert mode_name_from_custom_mode(4 << 16 | 1 << 24) == "HOLD"
    assert mode_name_from_custom_mode(9 << 16) == "UNKNOWN(9,0)"
    with pytest.raises(ValueError, match="unknown mode"):
        custom_mode_from_name("ACRO_PLUS")


def test_state_from_a_realistic_message_sequence() -> None:
    mav = dialect.codec(7, 1)
    armed = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    msgs = _wire(
        [
            mav.heartbeat_encode(
                mavlink.MAV_TYPE_COAXIAL,
                mavlink.MAV_AUTOPILOT_GENERIC,
                armed,
                custom_mode_from_name("MISSION"),
                mavlink.MAV_STATE_ACTIVE,
            ),
            mav.local_position_ned_encode(12_345, 1.0, -2.0, -1.5, 0.5, 0.0, -0.1),
            mav.attitude_encode(12_350, 0.1, -0.05, 1.2, 0, 0, 0),
            mav.attitude_quaternion_encode(12_350, 1.0, 0, 0, 0, 0, 0, 0, [0, 0, 0, 0]),
            mav.global_position_int_encode(
                12_360, 473977420, 85455940, 489500, 1500, 50, 0, -10, 0
            ),
            mav.sys_status_encode(1, 1, 1, 0, 11_750, 420, 64, 0, 0, 0, 0, 0, 0),
            mav.extended_sys_state_encode(0, mavlink.MAV_LANDED_STATE_IN_AIR),
            mav.estimator_status_encode(12_400_000, 0b1111, 0.2, 1.3, 0.1, 0.1, 0, 0, 0.01, 0.02),
            mav.mission_current_encode(2, 5, mavlink.MISSION_STATE_ACTIVE, 0),
            mav.mission_item_reached_encode(1),
            mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, b"Offboard lost: holding"),
            mav.gps_global_origin_encode(473977420, 85455940, 488000),
        ]
    )
    st = VehicleState(sysid=7)
    for i, m in enumerate(msgs):
        st.apply(m, rx_time_s=100.0 + i * 0.01)
    assert st.armed and st.mode_name == "MISSION" and st.mav_type == mavlink.MAV_TYPE_COAXIAL
    assert st.pos_ned_m == pytest.approx((1.0, -2.0, -1.5))
    assert st.vel_ned_mps == pytest.approx((0.5, 0.0, -0.1))
    assert (st.roll_rad, st.yaw_rad) == pytest.approx((0.1, 1.2))
    assert (st.lat_deg, st.lon_deg, st.alt_msl_m, st.rel_alt_m) == pytest.approx(
        (47.397742, 8.545594, 489.5, 1.5)
    )
    assert st.battery_v == pytest.approx(11.75) and st.battery_a == pytest.approx(4.2)
    assert st.battery_remaining_frac == pytest.approx(0.64)
    assert st.landed_state == "IN_AIR"
    assert st.estimator_health == "pos_h>1"  # solution flags fine, horizontal ratio 1.3 fails
    assert (st.mission_seq, st.mission_total, st.mission_reached_seq) == (2, 5, 1)
    assert not st.mission_complete
    assert st.last_statustext is not None and st.last_statustext.text == "Offboard lost: holding"
    assert st.last_statustext.severity_name == "WARNING"
    assert st.origin == GeodeticOrigin(47.397742, 8.545594, 488.0)
    assert st.vehicle_time_s == pytest.approx(12.36)  # time_usec 12.4 s is ESTIMATOR's; last ms
    assert st.link_quality_frac == 1.0
    assert st.seconds_since_heartbeat(101.0) == pytest.approx(1.0)


def test_mission_complete_from_state_or_last_item() -> None:
    mav = dialect.codec(7, 1)
    st = VehicleState(sysid=7)
    for m in _wire(
        [
            mav.mission_current_encode(4, 5, mavlink.MISSION_STATE_ACTIVE, 0),
            mav.mission_item_reached_encode(4),
        ]
    ):
        st.apply(m, 0.0)
    assert st.mission_complete
    st2 = VehicleState(sysid=7)
    st2.apply(_wire([mav.mission_current_encode(1, 5, mavlink.MISSION_STATE_COMPLETE, 0)])[0], 0.0)
    assert st2.mission_complete


def test_sequence_gaps_give_link_quality() -> None:
    t = SequenceTracker()
    for seq in [250, 251, 252, 254, 255, 0, 3]:  # lost 253, 1, 2 (wrapping at 256)
        t.observe(seq)
    assert (t.received, t.lost) == (7, 3)
    assert t.quality_frac == pytest.approx(0.7)


def test_link_quality_counts_lost_packets_on_the_wire() -> None:
    mav = dialect.codec(7, 1)
    msgs = _wire([mav.attitude_encode(i, 0, 0, 0, 0, 0, 0) for i in range(20)])
    st = VehicleState(sysid=7)
    for i, m in enumerate(msgs):
        if i % 4 != 3:  # drop every fourth packet
            st.apply(m, 0.0)
    assert st.link_quality_frac == pytest.approx(15 / 19)


def test_gcs_heartbeat_does_not_make_a_vehicle() -> None:
    mav = dialect.codec(7, 1)
    st = VehicleState(sysid=7)
    hb = mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    st.apply(_wire([hb])[0], 1.0)
    assert st.last_heartbeat_s is None


def test_conditions_parse_and_judge() -> None:
    st = VehicleState(sysid=1, armed=True, pos_ned_m=(1.0, 1.0, -1.6), landed_state="IN_AIR")
    st.custom_mode = custom_mode_from_name("HOLD")
    cases = {
        ("armed",): True,
        ("disarmed",): False,
        ("in-air",): True,
        ("landed",): False,
        ("mode", "hold"): True,
        ("mode", "LAND"): False,
        ("altitude", "1.5"): True,
        ("altitude", "1.7"): False,
        ("position", "1", "1.2", "-1.6"): True,
        ("position", "1", "1.2", "-1.6", "0.1"): False,
    }
    for words, expected in cases.items():
        predicate, _ = parse_condition(list(words))
        assert predicate(st) is expected, words
    for bad in (
        ["mode", "WARP"],
        ["altitude"],
        ["position", "1", "2"],
        ["fly"],
        [],
        ["armed", "now"],
        ["position", "0", "0", "0", "-1"],
    ):
        with pytest.raises(ValueError):
            parse_condition(bad)


def test_status_table_has_every_vehicle_and_column() -> None:
    a = VehicleState(
        sysid=2,
        armed=True,
        pos_ned_m=(1.0, 2.0, -1.5),
        battery_v=11.8,
        battery_remaining_frac=0.9,
        last_heartbeat_s=9.5,
    )
    b = VehicleState(sysid=10)
    text = format_table({10: b, 2: a}, now_s=10.0)
    lines = text.splitlines()
    assert lines[0].split()[:3] == ["id", "mode", "armed"]
    assert lines[1].split()[0] == "2" and lines[2].split()[0] == "10"
    assert "ARMED" in lines[1] and "11.80V 90%" in lines[1] and "+1.00 +2.00 -1.50" in lines[1]
    assert format_table({}, 0.0) == "no vehicles heard"


def test_manual_keys_move_and_clip_sticks() -> None:
    s = Sticks()
    for _ in range(15):
        s = apply_key(s, "w")
    assert s.x == 1.0
    s = apply_key(apply_key(s, "a"), " ")
    assert (s.x, s.y, s.r) == (0.0, 0.0, 0.0) and s.z == 0.5
    for _ in range(8):
        s = apply_key(s, "f")
    assert s.z == 0.0
    assert apply_key(s, "?") == s and apply_key(s, "x") is None


def test_chunked_statustext_is_joined() -> None:
    mav = dialect.codec(7, 1)
    long_text = "Prearm: mocap lost for more than the allowed time, check the tracking relay"
    chunks = [long_text[:50].encode(), long_text[50:].encode()]
    msgs = _wire(
        [mav.statustext_encode(mavlink.MAV_SEVERITY_ERROR, c, 9, i) for i, c in enumerate(chunks)]
        + [mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"Mode HOLD", 0, 0)]
    )
    st = VehicleState(sysid=7)
    for m in msgs:
        st.apply(m, 0.0)
    assert [s.text for s in st.statustexts] == [long_text, "Mode HOLD"]
