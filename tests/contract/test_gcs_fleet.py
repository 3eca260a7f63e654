"""The fleet library against scripted MAVLink vehicles over real loopback UDP.

Several vehicles send from their own ports to one GCS port, as the contract says; every test
checks what crossed the wire at the vehicle's end as well as what the GCS reports.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator

import pytest

from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from gcs.files import MissionItem, load_mission
from gcs.fleet import Fleet
from gcs.scripted_peer import PeerScript, ScriptedPeer

pytestmark = pytest.mark.contract

DATA_PLAN = "tests/data/gcs/square.plan"


@pytest.fixture
def fleet() -> Iterator[Fleet]:
    f = Fleet(["udpin:127.0.0.1:0"], timeout_s=0.3, retries=2).start()
    yield f
    f.close()


def _peers(fleet: Fleet, ids: list[int], **scripts: PeerScript) -> list[ScriptedPeer]:
    addr = fleet.links[0].address
    peers = [ScriptedPeer(i, addr, scripts.get(f"v{i}")).start() for i in ids]
    assert fleet.wait_for_vehicles(len(ids), timeout_s=5.0) == sorted(ids)
    return peers


def _commands(peer: ScriptedPeer) -> list:
    """COMMAND_LONGs the peer got, less the GCS's own origin request at discovery."""
    return [
        m for _, m in peer.messages("COMMAND_LONG") if m.command != mavlink.MAV_CMD_REQUEST_MESSAGE
    ]


def _stop(peers: list[ScriptedPeer]) -> None:
    for p in peers:
        p.stop()


def test_discovers_three_vehicles_on_one_port_and_tracks_each(fleet: Fleet) -> None:
    peers = _peers(fleet, [3, 1, 2])
    try:
        # Each vehicle's state comes from its own packets: positions differ by its phase.
        time.sleep(0.3)
        states = fleet.states()
        assert sorted(states) == [1, 2, 3]
        positions = [states[i].pos_ned_m for i in (1, 2, 3)]
        assert all(p is not None and abs(p[2] + 1.5) < 1e-6 for p in positions)
        assert len({round(p[0], 3) for p in positions}) == 3
        for st in states.values():
            assert st.mav_type == mavlink.MAV_TYPE_COAXIAL and st.link_quality_frac > 0.99
        assert fleet.resolve_targets("all") == [1, 2, 3]
    finally:
        _stop(peers)


def test_arm_acks_per_vehicle_and_goes_to_each_own_address(fleet: Fleet) -> None:
    peers = _peers(fleet, [1, 2, 3])
    try:
        results = fleet.arm([1, 3])
        assert list(results) == [1, 3]
        assert all(r.ok and r.status == "ACCEPTED" and r.attempts == 1 for r in results.values())
        # Commands reached the right vehicles only (the pymavlink udpin pitfall would send both
        # to whichever vehicle spoke last).
        cmds = {p.sysid: _commands(p) for p in peers}
        assert [m.target_system for m in cmds[1]] == [1]
        assert cmds[2] == []
        assert [m.target_system for m in cmds[3]] == [3]
        assert cmds[1][0].command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        assert cmds[1][0].param1 == 1
        waited = fleet.wait_until("1,3", lambda s: s.armed, timeout_s=2.0)
        assert all(r.ok for r in waited.values())
        assert not fleet.state(2).armed
    finally:
        _stop(peers)


def test_retries_then_succeeds_and_timeouts_are_reported(fleet: Fleet) -> None:
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    peers = _peers(
        fleet,
        [1, 2, 3],
        v1=PeerScript(drop_first={arm: 2}),
        v2=PeerScript(silent={arm}),
        v3=PeerScript(command_results={arm: mavlink.MAV_RESULT_DENIED}),
    )
    try:
        start = time.monotonic()
        results = fleet.arm("all")
        wall_s = time.monotonic() - start
        assert results[1].ok and results[1].attempts == 3
        assert results[2].status == "TIMEOUT" and results[2].attempts == 3 and not results[2].ok
        assert results[2].elapsed_s == pytest.approx(0.9, abs=0.15)  # 3 x 0.3 s
        assert results[3].status == "DENIED" and results[3].attempts == 1 and not results[3].ok
        # Vehicles are asked in parallel: the silent one costs its own timeouts only.
        assert wall_s < 1.3
        # Retries carry an increasing confirmation number, as COMMAND_LONG says.
        confirmations = [m.confirmation for m in _commands(peers[1])]
        assert confirmations == [0, 1, 2]
    finally:
        _stop(peers)


def test_set_mode_by_name_sends_the_whole_custom_mode(fleet: Fleet) -> None:
    peers = _peers(fleet, [5])
    try:
        r = fleet.set_mode(5, "flock")[5]
        assert r.ok
        cmd = _commands(peers[0])[-1]
        assert cmd.command == mavlink.MAV_CMD_DO_SET_MODE
        # PX4's layout (main 12 << 16), whole: no vehicle reads it as another tool's small number.
        assert (cmd.param1, cmd.param2, cmd.param3) == (
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            12 << 16,
            0,
        )
        assert fleet.wait_until(5, lambda s: s.mode_name == "FLOCK", 2.0)[5].ok
        with pytest.raises(ValueError, match="unknown mode"):
            fleet.set_mode(5, "LOITER")
    finally:
        _stop(peers)


def test_takeoff_land_return_send_contract_commands(fleet: Fleet) -> None:
    peers = _peers(fleet, [1])
    try:
        assert fleet.takeoff(1, 1.5)[1].ok
        assert fleet.land(1)[1].ok
        assert fleet.return_to_launch(1)[1].ok
        assert fleet.mission_start(1)[1].ok
        sent = _commands(peers[0])
        assert [m.command for m in sent] == [22, 21, 20, 300]
        assert sent[0].param7 == pytest.approx(1.5)
        with pytest.raises(ValueError):
            fleet.takeoff(1, -1.0)
    finally:
        _stop(peers)


def test_unknown_vehicle_reports_no_link_and_bad_targets_raise(fleet: Fleet) -> None:
    peers = _peers(fleet, [1])
    try:
        fleet.groups["pair"] = [1, 9]
        results = fleet.arm("pair")
        assert results[1].ok and results[9].status == "NO_LINK"
        with pytest.raises(ValueError, match="neither a system id nor a group"):
            fleet.resolve_targets("left")
        with pytest.raises(ValueError, match="out of range"):
            fleet.resolve_targets([0])
    finally:
        _stop(peers)


def test_mission_upload_follows_the_protocol(fleet: Fleet) -> None:
    peers = _peers(fleet, [1, 2])
    items = load_mission(DATA_PLAN).items
    try:
        results = fleet.mission_upload("all", items)
        assert all(r.ok and r.status == "ACCEPTED" for r in results.values())
        for p in peers:
            counts = [m for _, m in p.messages("MISSION_COUNT")]
            assert [(m.count, m.target_system) for m in counts] == [(len(items), p.sysid)]
            sent = [m for _, m in p.messages("MISSION_ITEM_INT")]
            assert [m.seq for m in sent] == list(range(len(items)))
            assert [(m.command, m.frame) for m in p.mission] == [
                (it.command, it.frame) for it in items
            ]
            assert p.mission[1].x == 473977690 and p.mission[1].y == 85455940
            assert p.mission[1].z == pytest.approx(1.5)
        # Download gives back what was uploaded.
        down = fleet.mission_download(2)[2]
        assert down.ok and len(down.value) == len(items)
        assert all(a.same_as(b) for a, b in zip(items, down.value, strict=True))
        with pytest.raises(ValueError, match="not MissionItem"):
            fleet.mission_upload(1, [items[0], (16, 1, 0, 0)])
        assert len(peers[0].messages("MISSION_COUNT")) == 1  # the bad list sent nothing
        cleared = fleet.mission_clear("all")
        assert all(r.ok for r in cleared.values()) and peers[0].mission == []
    finally:
        _stop(peers)


def test_mission_upload_resends_lost_items_and_times_out_honestly(fleet: Fleet) -> None:
    items = [MissionItem(16, 1, (0, 0, 0, 0, float(i), 0.0, -1.5)) for i in range(4)]
    peers = _peers(
        fleet, [1, 2], v1=PeerScript(drop_mission_items=2), v2=PeerScript(drop_mission_items=99)
    )
    try:
        results = fleet.mission_upload("all", items)
        assert results[1].ok and results[1].attempts == 3  # two items lost, resent on timeout
        assert [m.x for m in peers[0].mission] == [0, 10000, 20000, 30000]
        assert results[2].status == "TIMEOUT" and not results[2].ok
        assert "0/4" not in results[2].detail and "1/4 items sent" in results[2].detail
        assert peers[1].mission == []  # the failed upload left the old (empty) mission intact
    finally:
        _stop(peers)


def test_param_get_set_list_and_refusal(fleet: Fleet) -> None:
    peers = _peers(fleet, [1, 2], v2=PeerScript(param_limits={"MPC_XY_VEL_MAX": (0.0, 3.0)}))
    try:
        assert fleet.param_get(1, "MPC_XY_VEL_MAX")[1].value == pytest.approx(2.0)
        ok = fleet.param_set("all", "MPC_XY_VEL_MAX", 2.5)
        assert all(r.ok for r in ok.values())
        assert peers[0].script.params["MPC_XY_VEL_MAX"] == pytest.approx(2.5)
        refused = fleet.param_set(2, "MPC_XY_VEL_MAX", 7.0)[2]
        assert refused.status == "REJECTED" and refused.value == pytest.approx(2.5)
        listed = fleet.param_list("all")
        assert listed[1].ok and listed[1].value == {
            "MPC_XY_VEL_MAX": 2.5,
            "MPC_Z_VEL_MAX_UP": 1.0,
            "COM_OF_LOSS_T": 1.0,
        }
        missing = fleet.param_get(1, "NO_SUCH")[1]
        assert missing.status == "TIMEOUT" and missing.attempts == 3
        many = fleet.param_set_many(1, {"COM_OF_LOSS_T": 0.5, "NO_SUCH": 1.0})[1]
        assert many.status == "PARTIAL" and many.value["COM_OF_LOSS_T"].ok
        with pytest.raises(ValueError, match="bad parameter name"):
            fleet.param_set(1, "name with spaces", 1.0)
        with pytest.raises(ValueError, match="not finite"):
            fleet.param_set(1, "COM_OF_LOSS_T", math.inf)
    finally:
        _stop(peers)


def test_velocity_stream_keeps_at_least_10_hz_until_stopped(fleet: Fleet) -> None:
    peers = _peers(fleet, [1, 2, 3])
    try:
        ids = fleet.start_velocity("all", (0.5, -0.2, 0.0), yaw_rate_radps=0.1)
        assert ids == [1, 2, 3]
        fleet.start_manual(1, 0.0, 0.0, 0.5, 0.0)
        time.sleep(2.0)
        with pytest.raises(ValueError, match="stream kind"):
            fleet.stop_streams("all", "thrust")
        fleet.stop_streams("all", "velocity")
        time.sleep(0.2)
        n_at_stop = {p.sysid: len(p.messages("SET_POSITION_TARGET_LOCAL_NED")) for p in peers}
        time.sleep(0.3)
        for p in peers:
            stamps = [t for t, _ in p.messages("SET_POSITION_TARGET_LOCAL_NED")]
            assert len(stamps) == n_at_stop[p.sysid], "stream went on after stop"
            span = stamps[-1] - stamps[0]
            rate_hz = (len(stamps) - 1) / span
            gaps = [b - a for a, b in itertools.pairwise(stamps)]
            assert rate_hz >= 10.0 and max(gaps) < 0.1, (rate_hz, max(gaps))
            m = p.messages("SET_POSITION_TARGET_LOCAL_NED")[-1][1]
            assert (m.target_system, m.coordinate_frame) == (p.sysid, mavlink.MAV_FRAME_LOCAL_NED)
            assert (m.vx, m.vy, m.vz, m.yaw_rate) == pytest.approx((0.5, -0.2, 0.0, 0.1))
            assert m.type_mask & 0b111 == 0b111 and not m.type_mask & (1 << 11)
        # Stopping the velocity stream left vehicle 1's manual stream running.
        n_manual = len(peers[0].messages("MANUAL_CONTROL"))
        time.sleep(0.3)
        assert len(peers[0].messages("MANUAL_CONTROL")) >= n_manual + 4
        fleet.stop_streams(1)
    finally:
        _stop(peers)


def test_manual_control_stream_scaled(fleet: Fleet) -> None:
    peers = _peers(fleet, [4])
    try:
        fleet.start_manual(4, x=0.5, y=-0.25, z=0.6, r=0.0)
        time.sleep(0.5)
        fleet.stop_streams(4, "manual")
        got = peers[0].messages("MANUAL_CONTROL")
        assert len(got) >= 5
        m = got[-1][1]
        assert (m.target, m.x, m.y, m.z, m.r) == (4, 500, -250, 600, 0)
        with pytest.raises(ValueError):
            fleet.start_manual(4, x=0.0, y=0.0, z=-0.1, r=0.0)
    finally:
        _stop(peers)


def test_goto_uses_do_reposition_through_the_vehicle_origin(fleet: Fleet) -> None:
    peers = _peers(fleet, [1])
    try:
        r = fleet.goto(1, (2.0, -1.0, -1.5))[1]
        assert r.ok and r.status == "ACCEPTED"
        cmd = peers[0].messages("COMMAND_INT")[-1][1]
        assert cmd.command == mavlink.MAV_CMD_DO_REPOSITION
        origin = GeodeticOrigin(47.3977420, 8.5455940, 488.0)
        n, e, d = origin.to_ned(cmd.x / 1e7, cmd.y / 1e7, cmd.z)
        assert (n, e, d) == pytest.approx((2.0, -1.0, -1.5), abs=0.02)
    finally:
        _stop(peers)


def test_goto_without_origin_falls_back_to_an_echoed_position_target(fleet: Fleet) -> None:
    addr = fleet.links[0].address
    peer = ScriptedPeer(1, addr, origin_dege7=None).start()
    try:
        fleet.wait_for_vehicles(1, 5.0)
        r = fleet.goto(1, (1.0, 1.0, -2.0))[1]
        assert r.ok and "echoed" in r.detail
        sp = peer.messages("SET_POSITION_TARGET_LOCAL_NED")[-1][1]
        assert (sp.x, sp.y, sp.z) == (1.0, 1.0, -2.0)
    finally:
        peer.stop()


def test_gcs_heartbeat_identity_and_rate(fleet: Fleet) -> None:
    peers = _peers(fleet, [1])
    try:
        time.sleep(2.2)
        hbs = peers[0].messages("HEARTBEAT")
        assert 2 <= len(hbs) <= 4
        m = hbs[-1][1]
        assert (m.get_srcSystem(), m.get_srcComponent()) == (246, 191)
        assert m.type == mavlink.MAV_TYPE_GCS
        gaps = [b[0] - a[0] for a, b in itertools.pairwise(hbs)]
        assert all(abs(g - 1.0) < 0.15 for g in gaps)
    finally:
        _stop(peers)


def test_gcs_heartbeat_can_be_paused(fleet: Fleet) -> None:
    peers = _peers(fleet, [1])
    try:
        fleet.heartbeat_enabled = False
        time.sleep(0.2)
        n = len(peers[0].messages("HEARTBEAT"))
        time.sleep(1.5)
        assert len(peers[0].messages("HEARTBEAT")) == n
        fleet.heartbeat_enabled = True
        time.sleep(1.2)
        assert len(peers[0].messages("HEARTBEAT")) > n
    finally:
        _stop(peers)


def test_raw_subscription_sees_one_vehicles_types(fleet: Fleet) -> None:
    peers = _peers(fleet, [1, 2])
    try:
        with fleet.subscribe(2, ["ATTITUDE"]) as sub:
            got = [sub.get(1.0) for _ in range(5)]
        assert all(m is not None and m.get_type() == "ATTITUDE" for m in got)
        assert {m.get_srcSystem() for m in got} == {2}
    finally:
        _stop(peers)


def test_command_int_carries_integer_positions(fleet: Fleet) -> None:
    peers = _peers(fleet, [2])
    try:
        r = fleet.command_int(
            2,
            mavlink.MAV_CMD_DO_SET_HOME,
            mavlink.MAV_FRAME_GLOBAL,
            (0.0,),
            473977500,
            85456000,
            488.5,
        )[2]
        assert r.ok
        m = peers[0].messages("COMMAND_INT")[-1][1]
        assert (m.command, m.frame, m.x, m.y) == (179, 0, 473977500, 85456000)
        assert m.z == pytest.approx(488.5) and m.param1 == 0.0 and math.isnan(m.param2)
        with pytest.raises(ValueError, match="4 float parameters"):
            fleet.command_int(2, 179, 0, (0, 0, 0, 0, 0), 0, 0, 0.0)
    finally:
        _stop(peers)


def test_fleet_asks_a_new_vehicle_for_its_origin(fleet: Fleet) -> None:
    peers = _peers(fleet, [8], v8=PeerScript(announce_origin=False))
    try:
        got = fleet.wait_until(8, lambda s: s.origin is not None, 3.0)[8]
        assert got.ok
        asks = [
            m
            for _, m in peers[0].messages("COMMAND_LONG")
            if m.command == mavlink.MAV_CMD_REQUEST_MESSAGE
        ]
        assert [m.param1 for m in asks] == [mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN]
        assert fleet.state(8).origin == GeodeticOrigin(47.397742, 8.545594, 488.0)
    finally:
        _stop(peers)
