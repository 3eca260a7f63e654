"""The GCS library against the real autopilot (in-process, resting on the arena floor) over
real loopback UDP: a bridge thread steps the contract harness's vehicle about as fast as real
time (its clock is sim time; our timeouts are wall time) and forwards its MAVLink both ways.

This proves the GCS side of the contract with the vehicle that will fly, before the full SITL
process tree (`ultraswarm sitl`) can be used in tests.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import dialect
from dialect import mavlink
from gcs.files import load_mission
from gcs.files.mission_item import MissionItem
from gcs.fleet import Fleet
from gcs.signing import key_from_passphrase
from gcs.telemetry_log import SessionRecorder

pytestmark = pytest.mark.contract

harness = pytest.importorskip("tests.contract.harness")
DATA = Path(__file__).resolve().parents[1] / "data" / "gcs"
STEP_S = 0.01


class VehicleBridge:
    """One in-process vehicle on its own UDP port, sending to the GCS address and to every
    address it has heard from (as the runtime does). trusted: its peers may set signing keys."""

    def __init__(
        self,
        sysid: int,
        gcs_address: tuple[str, int],
        tmp_path: Path,
        trusted: bool = False,
        lose: Callable[[str, str], bool] | None = None,
    ) -> None:
        """lose(direction "in" / "out", message type) -> True drops that datagram."""
        self.vehicle = harness.make_vehicle(params_path=tmp_path / f"v{sysid}.params", sysid=sysid)
        self.world = harness.RestingWorld(self.vehicle, seed=sysid)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.gcs_address = gcs_address
        self.peers: dict[tuple[str, int], None] = {gcs_address: None}
        self.trusted = trusted
        self.lose = lose or (lambda _d, _t: False)
        self._types = dialect.codec(0, 0)
        self.sim_s = 0.0
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"bridge-{sysid}", daemon=True)

    def _run(self) -> None:
        try:
            t0 = time.monotonic()
            while not self._stop.is_set():
                while True:
                    try:
                        data, addr = self.sock.recvfrom(65535)
                    except BlockingIOError:
                        break
                    self.peers.setdefault(addr, None)
                    if not self.lose("in", self._type(data)):
                        self.vehicle.receive_mavlink(data, addr, trusted=self.trusted)
                self.world.run_s(STEP_S)
                self.sim_s += STEP_S
                for peer, data in self.vehicle.take_outgoing():
                    if self.lose("out", self._type(data)):
                        continue
                    for addr in self.peers if peer is None else [peer]:
                        self.sock.sendto(data, addr)
                ahead_s = self.sim_s - (time.monotonic() - t0)
                if ahead_s > 0:
                    time.sleep(ahead_s)
        except BaseException as exc:  # surfaced by the test, not lost in a thread
            self.error = exc

    def _type(self, data: bytes) -> str:
        msgs = self._types.parse_buffer(data) or []
        return msgs[0].get_type() if msgs else ""

    def start(self) -> VehicleBridge:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.sock.close()
        assert self.error is None, self.error


@pytest.fixture
def session(tmp_path: Path) -> Iterator[tuple[Fleet, VehicleBridge, SessionRecorder]]:
    recorder = SessionRecorder(tmp_path / "s.tlog", tmp_path / "s.rrd")
    fleet = Fleet(["udpin:127.0.0.1:0"], recorder=recorder, timeout_s=0.5, retries=2).start()
    bridge = VehicleBridge(1, fleet.links[0].address, tmp_path).start()
    try:
        assert fleet.wait_for_vehicles(1, 10.0) == [1]
        # Past the estimator's ground alignment, as the harness's own fixtures wait.
        fleet.wait_until(1, lambda s: (s.vehicle_time_s or 0.0) >= 2.5, 15.0)
        yield fleet, bridge, recorder
    finally:
        bridge.stop()
        fleet.close()
        recorder.close()


def test_state_from_the_real_vehicle(session) -> None:
    fleet, _, _ = session
    st = fleet.state(1)
    assert st.mode_name == "HOLD" and not st.armed and st.landed_state == "ON_GROUND"
    assert st.pos_ned_m is not None
    assert math.dist(st.pos_ned_m, (0.5, -0.25, -0.06)) < 0.05  # the harness's resting pose
    assert st.battery_v == pytest.approx(11.8, abs=0.1)
    # ESTIMATOR_STATUS comes at a few Hz: the aligned flags may need one more report.
    assert fleet.wait_until(1, lambda s: s.estimator_health == "OK", 3.0)[1].ok
    assert st.origin is not None and st.origin.lat_deg == pytest.approx(47.3977)
    assert st.link_quality_frac == 1.0


def test_params_list_set_refuse_against_the_vehicle(session) -> None:
    fleet, _, _ = session
    listed = fleet.param_list(1)[1]
    assert listed.ok and len(listed.value) > 20 and "COM_DISARM_LAND" in listed.value
    assert fleet.param_set(1, "COM_DISARM_LAND", 3.5)[1].ok
    assert fleet.param_get(1, "COM_DISARM_LAND")[1].value == pytest.approx(3.5)
    refused = fleet.param_set(1, "COM_DISARM_LAND", 99.0)[1]  # range 0..20 s
    assert refused.status == "REJECTED" and refused.value == pytest.approx(3.5)


@pytest.mark.parametrize("name", ["square.plan", "square.waypoints"])
def test_mission_files_beyond_the_arena_are_refused_with_the_item(session, name: str) -> None:
    """The square files reach 8 m from this vehicle's origin, past the 6 m arena: refused as a
    whole with the first item outside (issue 13), the vehicle's mission unchanged."""
    fleet, bridge, _ = session
    up = fleet.mission_upload(1, load_mission(DATA / name).items)[1]
    assert up.status == "DENIED", up.line()
    texts = [t.text for t in fleet.state(1).statustexts]
    assert any("outside arena" in t and "Mission refused: item" in t for t in texts), texts
    assert bridge.vehicle.commander.status().mission_count == 0


@pytest.mark.parametrize("name", ["arena_local.plan"])
def test_mission_files_upload_and_download_against_the_vehicle(session, name: str) -> None:
    fleet, _, _ = session
    items = load_mission(DATA / name).items
    up = fleet.mission_upload(1, items)[1]
    assert up.ok, up.line()
    down = fleet.mission_download(1)[1]
    assert down.ok and len(down.value) == len(items)
    for a, b in zip(items, down.value, strict=True):
        assert (a.command, a.frame) == (b.command, b.frame)
        assert b.params[4:6] == pytest.approx(a.params[4:6], abs=2e-7)
    assert fleet.mission_clear(1)[1].ok
    assert fleet.mission_download(1)[1].value == []


def test_mode_arm_and_refusals_come_back_as_acks(session) -> None:
    fleet, _, _ = session
    assert fleet.set_mode(1, "POSCTL")[1].ok
    assert fleet.wait_until(1, lambda s: s.mode_name == "POSCTL", 3.0)[1].ok
    assert fleet.arm(1)[1].ok
    assert fleet.wait_until(1, lambda s: s.armed, 3.0)[1].ok
    goto = fleet.goto(1, (0.0, 0.0, -1.0))[1]  # on the ground: the vehicle refuses
    assert goto.status == "DENIED" and goto.attempts == 1
    assert fleet.disarm(1, force=True)[1].ok
    assert fleet.wait_until(1, lambda s: not s.armed, 3.0)[1].ok
    texts = [s.text for s in fleet.state(1).statustexts]
    assert any("refused" in t.lower() for t in texts), texts


def test_session_logs_hold_the_real_vehicles_telemetry(session, tmp_path: Path) -> None:
    fleet, _, recorder = session
    time.sleep(1.0)
    st = fleet.state(1)
    assert st.msg_counts.get("LOCAL_POSITION_NED", 0) > 10
    assert st.msg_counts.get("ATTITUDE_QUATERNION", 0) > 10
    assert recorder.dropped == 0


def test_gcs_signs_and_an_unsigned_gcs_on_another_port_is_told_why(tmp_path: Path) -> None:
    signed = Fleet(
        ["udpin:127.0.0.1:0"], signing_key=key_from_passphrase("arena"), timeout_s=0.5
    ).start()
    bridge = VehicleBridge(1, signed.links[0].address, tmp_path, trusted=True).start()
    unsigned = None
    try:
        assert signed.wait_for_vehicles(1, 10.0) == [1]
        unsigned = Fleet(
            [f"udpout:127.0.0.1:{bridge.sock.getsockname()[1]}"], sysid=247, timeout_s=0.5
        ).start()
        assert unsigned.wait_for_vehicles(1, 10.0) == [1]
        assert unsigned.set_mode(1, "POSCTL")[1].ok  # no key on the vehicle yet
        setup = signed.setup_signing(1)[1]
        assert setup.ok, setup.line()
        assert bridge.vehicle.endpoint.signing.enabled
        assert signed.set_mode(1, "HOLD")[1].ok
        refused = unsigned.set_mode(1, "POSCTL", retries=0)[1]
        assert refused.status == "TIMEOUT"
        assert unsigned.wait_until(
            1,
            lambda s: any("unsigned COMMAND_LONG refused" in t.text for t in s.statustexts),
            2.0,
        )[1].ok
        assert unsigned.state(1).mode_name == "HOLD"  # the unsigned GCS still reads telemetry
        assert signed.setup_signing(1, enable=False)[1].ok
        assert unsigned.set_mode(1, "POSCTL")[1].ok
    finally:
        if unsigned is not None:
            unsigned.close()
        bridge.stop()
        signed.close()


def test_mission_upload_recovers_lost_items_one_by_one(tmp_path: Path) -> None:
    """Items 1 and 2 are lost once each on the way to the vehicle, and the vehicle's final
    MISSION_ACK once on the way back: each lost item is sent again on its own (our resend or the
    vehicle's request, whichever comes first), the vehicle repeats its answer to the resent last
    item, and the transfer is never started over."""
    lost = {"in": {"MISSION_ITEM_INT": [1, 2]}, "out": {"MISSION_ACK": [0]}}
    seen: dict[tuple[str, str], int] = {}

    def lose(direction: str, kind: str) -> bool:
        n = seen[(direction, kind)] = seen.get((direction, kind), 0) + 1
        return n - 1 in lost.get(direction, {}).get(kind, [])

    fleet = Fleet(["udpin:127.0.0.1:0"], timeout_s=0.5, retries=4).start()
    bridge = VehicleBridge(1, fleet.links[0].address, tmp_path, lose=lose).start()
    try:
        assert fleet.wait_for_vehicles(1, 10.0) == [1]
        items = [
            MissionItem(
                mavlink.MAV_CMD_NAV_WAYPOINT,
                mavlink.MAV_FRAME_LOCAL_NED,
                (0, 0, 0, math.nan, float(i), 1.0, -1.5),
            )
            for i in range(4)
        ]
        up = fleet.mission_upload(1, items)[1]
        assert up.ok, up.line()
        assert seen[("in", "MISSION_COUNT")] == 1  # one transfer, never restarted
        # 4 items, the 2 lost ones again, and the last one again for the lost answer.
        assert seen[("in", "MISSION_ITEM_INT")] >= 7
        assert seen[("out", "MISSION_ACK")] == 2  # the lost answer was given again
        assert bridge.vehicle.commander.status().mission_count == 4
    finally:
        bridge.stop()
        fleet.close()
