"""Connection strings and the udpout / tcp transports over loopback."""

from __future__ import annotations

import socket
import threading

import pytest

import dialect
from dialect import mavlink
from gcs.fleet import Fleet
from gcs.links import LinkError, open_link, pack_message, parse_connection_string
from gcs.scripted_peer import ScriptedPeer

pytestmark = pytest.mark.contract


@pytest.mark.parametrize(
    ("spec", "parsed"),
    [
        ("udpin:0.0.0.0:14550", ("udpin", "0.0.0.0", 14550)),
        ("udp:127.0.0.1:14551", ("udpin", "127.0.0.1", 14551)),
        ("udpin::14550", ("udpin", "0.0.0.0", 14550)),
        ("udpout:10.0.0.5:14555", ("udpout", "10.0.0.5", 14555)),
        ("tcp:127.0.0.1:5760", ("tcp", "127.0.0.1", 5760)),
        ("/dev/ttyUSB0,921600", ("serial", "/dev/ttyUSB0", 921600)),
        ("/dev/ttyACM0", ("serial", "/dev/ttyACM0", 57600)),
        ("serial:/dev/ttyS1:115200", ("serial", "/dev/ttyS1", 115200)),
    ],
)
def test_connection_strings(spec: str, parsed: tuple[str, str, int]) -> None:
    assert parse_connection_string(spec) == parsed


@pytest.mark.parametrize(
    "spec", ["udpin:14550", "udpin:host:port", "udpout:1.2.3.4:70000", "/dev/ttyUSB0,fast", "x"]
)
def test_bad_connection_strings_say_why(spec: str) -> None:
    with pytest.raises(LinkError, match=repr(spec).replace("\\", "\\\\")[1:-1]):
        parse_connection_string(spec)


def test_udpin_port_in_use_is_a_clear_error() -> None:
    with Fleet(["udpin:127.0.0.1:0"]) as first:
        port = first.links[0].address[1]
        with pytest.raises(LinkError, match="cannot bind"):
            Fleet([f"udpin:127.0.0.1:{port}"])


def test_udpout_link_reaches_a_vehicle_that_listens() -> None:
    peer = ScriptedPeer(4, ("127.0.0.1", 9))  # told the GCS's address once it exists
    vehicle_port = peer.address[1]
    fleet = Fleet([f"udpout:127.0.0.1:{vehicle_port}"], timeout_s=0.3)
    peer.gcs_address = fleet.links[0].sock.getsockname()
    peer.start()
    fleet.start()
    try:
        assert fleet.wait_for_vehicles(1, 5.0) == [4]
        assert fleet.arm(4)[4].ok and peer.armed
    finally:
        fleet.close()
        peer.stop()


def test_another_component_of_a_system_does_not_take_its_route() -> None:
    # SITL sends each vehicle's truth (HIL_STATE_QUATERNION, component 158) from the simulator's
    # own socket: commands must still go where the vehicle's heartbeat comes from.
    link = open_link("udpin:127.0.0.1:0")
    gcs = ("127.0.0.1", link.local_port)
    vehicle, simulator = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    try:
        for s in (vehicle, simulator):
            s.bind(("127.0.0.1", 0))
            s.settimeout(2.0)
        autopilot, truth = dialect.codec(3, 1), dialect.codec(3, 158)
        heartbeat = autopilot.heartbeat_encode(
            mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0
        )
        vehicle.sendto(pack_message(autopilot, heartbeat), gcs)
        assert [m.get_type() for m in link.receive(2.0)] == ["HEARTBEAT"]
        hil = truth.hil_state_quaternion_encode(0, [1, 0, 0, 0], *[0] * 14)
        simulator.sendto(pack_message(truth, hil), gcs)
        assert [m.get_type() for m in link.receive(2.0)] == ["HIL_STATE_QUATERNION"]
        link.send(b"to vehicle 3", 3)
        assert vehicle.recvfrom(64)[0] == b"to vehicle 3"
        simulator.setblocking(False)
        with pytest.raises(BlockingIOError):
            simulator.recvfrom(64)
    finally:
        link.close()
        vehicle.close()
        simulator.close()


def test_tcp_link_to_a_vehicle_server() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    acks: list[int] = []

    def vehicle() -> None:
        conn, _ = server.accept()
        mav, rx = dialect.codec(6, 1), dialect.codec(0, 0)
        hb = mav.heartbeat_encode(mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 3)
        conn.sendall(pack_message(mav, hb))
        conn.settimeout(5.0)
        while mavlink.MAV_CMD_COMPONENT_ARM_DISARM not in acks:
            data = conn.recv(4096)
            if not data:
                break
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_LONG":
                    ack = mav.command_ack_encode(
                        m.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 246, 191
                    )
                    conn.sendall(pack_message(mav, ack))
                    acks.append(m.command)
        conn.close()

    t = threading.Thread(target=vehicle, daemon=True)
    t.start()
    with Fleet([f"tcp:127.0.0.1:{port}"], timeout_s=0.5) as fleet:
        assert fleet.wait_for_vehicles(1, 5.0) == [6]
        assert fleet.disarm(6)[6].ok
    t.join(timeout=5.0)
    server.close()
    # The GCS asked for the origin at discovery, then disarmed; then the vehicle hung up.
    assert acks[-1] == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert set(acks) <= {mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_REQUEST_MESSAGE}


def test_tcp_connection_refused_is_a_clear_error() -> None:
    port = socket.create_server(("127.0.0.1", 0)).getsockname()[1]  # closed at once
    with pytest.raises(LinkError, match="cannot connect"):
        Fleet([f"tcp:127.0.0.1:{port}"])


def test_a_dead_tcp_link_gives_link_errors_not_exceptions() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def vehicle_that_hangs_up() -> None:
        conn, _ = server.accept()
        mav = dialect.codec(6, 1)
        hb = mav.heartbeat_encode(mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 3)
        conn.sendall(pack_message(mav, hb))
        conn.close()

    t = threading.Thread(target=vehicle_that_hangs_up, daemon=True)
    t.start()
    with Fleet([f"tcp:127.0.0.1:{port}"], timeout_s=0.2, retries=1, ask_origin=False) as fleet:
        assert fleet.wait_for_vehicles(1, 5.0) == [6]
        t.join(timeout=5.0)
        results = [fleet.arm(6)[6] for _ in range(3)]  # the first write may still be accepted
        assert results[-1].status in ("LINK_ERROR", "TIMEOUT") and not results[-1].ok
        assert any(r.status == "LINK_ERROR" for r in results)
    server.close()
