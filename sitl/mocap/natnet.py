"""An emulated OptiTrack Motive server: NatNet over UDP, for testing the relay without cameras.

NatNet (OptiTrack's streaming protocol) has two UDP channels. The command port (1510) answers
NAT_CONNECT with NAT_SERVERINFO (server name and version, NatNet version, high-resolution clock
frequency, data port, multicast group) and NAT_REQUEST_MODELDEF with NAT_MODELDEF (the rigid-body
descriptions: name, id, parent, pivot offset, markers). Every camera frame then goes out as one
NAT_FRAMEOFDATA packet to the multicast group on the data port (1511). All little-endian, each
packet a (uint16 message id, uint16 payload bytes) header and its payload.

The packets here follow the NatNet 3.x / 4.0 layouts that OptiTrack documents and that
libmotioncapture's NatNet client (motioncapture on PyPI) parses without the SDK. NatNet 4.1 adds
size prefixes to each description and data section; that client does not read them, so 4.1 is not
offered.

The multicast datagrams are sent with TTL 0 on the loopback interface: they reach listeners on
this host only and never leave it (a TTL-0 multicast datagram is looped back, not transmitted).
"""

from __future__ import annotations

import multiprocessing
import os
import select
import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_FRAMEOFDATA = 7
NAT_UNRECOGNIZED_REQUEST = 100

DESCRIPTION_RIGID_BODY = 1
RIGID_BODY_TRACKED = 0x01  # rigid body params bit: tracked in this frame

DEFAULT_MULTICAST_GROUP = "239.255.42.99"  # Motive's default
SUPPORTED_VERSIONS = ((3, 0), (3, 1), (4, 0))
MAX_NAME_BYTES = 255  # Motive's names are at most 256 bytes with the NUL
CLOCK_HZ = 1_000_000  # the high-resolution timestamps here are microseconds


@dataclass(frozen=True, slots=True)
class RigidBodyPose:
    """One rigid body in one frame, in the mocap system's own frame and units.

    position: (x, y, z); quaternion: (qx, qy, qz, qw) as NatNet orders it; tracked: False sends
    the body with its tracking-valid bit cleared (markers lost), as Motive does."""

    body_id: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    tracked: bool = True
    mean_error: float = 0.0002


def _check_version(version: tuple[int, int]) -> tuple[int, int]:
    if tuple(version) not in SUPPORTED_VERSIONS:
        raise ValueError(f"NatNet version {version} is not one of {SUPPORTED_VERSIONS}")
    return (int(version[0]), int(version[1]))


def _cstring(text: str) -> bytes:
    data = text.encode("utf-8")
    if b"\0" in data or len(data) > MAX_NAME_BYTES:
        raise ValueError(f"name {text!r}: at most {MAX_NAME_BYTES} bytes and no NUL")
    return data + b"\0"


def _packet(message_id: int, payload: bytes) -> bytes:
    if len(payload) > 0xFFFF:
        raise ValueError(f"NatNet payload of {len(payload)} bytes does not fit a packet")
    return struct.pack("<HH", message_id, len(payload)) + payload


def server_info(
    version: tuple[int, int],
    data_port: int,
    multicast_group: str,
    app_name: str = "UltraSwarm Motive emulator",
) -> bytes:
    """The NAT_SERVERINFO packet (sServerDescription: name[256], app version[4], NatNet
    version[4], clock frequency u64, data port u16, multicast flag u8, group address[4])."""
    major, minor = _check_version(version)
    name = _cstring(app_name).ljust(256, b"\0")
    payload = (
        name
        + bytes((3, 0, 0, 0))
        + bytes((major, minor, 0, 0))
        + struct.pack("<QH?", CLOCK_HZ, data_port, True)
        + socket.inet_aton(multicast_group)
    )
    return _packet(NAT_SERVERINFO, payload)


def model_definitions(version: tuple[int, int], bodies: Sequence[tuple[int, str]]) -> bytes:
    """The NAT_MODELDEF packet describing rigid bodies (body_id, name), each a top-level body
    (parent -1) with its pivot at its origin and no markers listed."""
    major, _minor = _check_version(version)
    out = [struct.pack("<i", len(bodies))]
    for body_id, name in bodies:
        out.append(struct.pack("<i", DESCRIPTION_RIGID_BODY))
        out.append(_cstring(name))
        out.append(struct.pack("<iifff", body_id, -1, 0.0, 0.0, 0.0))
        if major >= 3:
            out.append(struct.pack("<i", 0))  # markers: positions, active labels (4.0: names)
    return _packet(NAT_MODELDEF, b"".join(out))


def frame_of_data(
    version: tuple[int, int],
    frame_number: int,
    bodies: Sequence[RigidBodyPose],
    exposure_us: int,
    transmit_us: int,
) -> bytes:
    """One NAT_FRAMEOFDATA packet: no marker sets, the rigid bodies, then the frame trailer
    (timecode, timestamp in seconds, camera mid-exposure / data-received / transmit ticks); the
    layout is the same from 3.0 to 4.0."""
    _check_version(version)
    out = [struct.pack("<iii", frame_number, 0, 0)]  # frame, marker sets, unlabelled markers
    out.append(struct.pack("<i", len(bodies)))
    for b in bodies:
        params = RIGID_BODY_TRACKED if b.tracked else 0
        out.append(struct.pack("<i3f4ffh", b.body_id, *b.position, *b.quaternion, b.mean_error,
                               params))  # fmt: skip
    out.append(struct.pack("<iiii", 0, 0, 0, 0))  # skeletons, labelled markers, plates, devices
    received_us = max(exposure_us, transmit_us - 500)
    out.append(struct.pack("<IIdQQQ", 0, 0, exposure_us / CLOCK_HZ, exposure_us, received_us,
                           transmit_us))  # fmt: skip
    out.append(struct.pack("<hi", 0, 0))  # frame params, end of data
    return _packet(NAT_FRAMEOFDATA, b"".join(out))


def _answer_commands(cmd: socket.socket, info: bytes, modeldef: bytes, parent_pid: int) -> None:
    """The command port's loop (in its own process, see NatNetServer)."""
    while os.getppid() == parent_pid:
        ready, _, _ = select.select([cmd], [], [], 0.2)
        if not ready:
            continue
        data, peer = cmd.recvfrom(65535)
        if len(data) < 4:
            continue
        (message_id,) = struct.unpack_from("<H", data)
        if message_id == NAT_CONNECT:
            reply = info
        elif message_id == NAT_REQUEST_MODELDEF:
            reply = modeldef
        else:
            reply = _packet(NAT_UNRECOGNIZED_REQUEST, b"")
        cmd.sendto(reply, peer)


class NatNetServer:
    """The emulated Motive: answers the command port, sends frames on demand.

    The command port is served by a forked child process: libmotioncapture's connect() holds
    Python's GIL while it waits for the answers, so a thread of the process that connects could
    never give them. command_port 0 binds a free port (see `command_port`); data_port is where
    frames go (the client binds it, so pick a free one). Frames go to multicast_group on the
    loopback interface with TTL 0. Use as a context manager, or call close()."""

    def __init__(
        self,
        bodies: Sequence[tuple[int, str]],
        data_port: int,
        *,
        version: tuple[int, int] = (3, 1),
        multicast_group: str = DEFAULT_MULTICAST_GROUP,
        host: str = "127.0.0.1",
        command_port: int = 0,
    ) -> None:
        self.version = _check_version(version)
        if not 0 < data_port < 65536:
            raise ValueError(f"data port {data_port} is not in 1..65535")
        if not socket.inet_aton(multicast_group)[0] & 0xF0 == 0xE0:
            raise ValueError(f"{multicast_group} is not a multicast group address")
        self.bodies = [(int(i), str(n)) for i, n in bodies]
        self._modeldef = model_definitions(self.version, self.bodies)
        self._info = server_info(self.version, data_port, multicast_group)
        self.data_address = (multicast_group, data_port)
        self._cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._cmd.bind((host, command_port))
        self.command_port = int(self._cmd.getsockname()[1])
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        self._data.setsockopt(
            socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1")
        )
        self.frames_sent = 0
        fork = multiprocessing.get_context("fork")
        self._responder = fork.Process(
            target=_answer_commands,
            args=(self._cmd, self._info, self._modeldef, os.getpid()),
            name="natnet-command",
            daemon=True,
        )
        self._responder.start()

    def send_frame(self, bodies: Sequence[RigidBodyPose], exposure_us: int, now_us: int) -> None:
        """Multicast one frame of data (timestamps on the server's microsecond clock)."""
        packet = frame_of_data(self.version, self.frames_sent, bodies, exposure_us, now_us)
        self._data.sendto(packet, self.data_address)
        self.frames_sent += 1

    def close(self) -> None:
        self._responder.terminate()
        self._responder.join(timeout=2.0)
        self._cmd.close()
        self._data.close()

    def __enter__(self) -> NatNetServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
