"""MAVLink transports for the GCS, from the usual connection strings.

    udpin:0.0.0.0:14550   listen; many vehicles may share the port, told apart by system id
    udp:0.0.0.0:14550     same as udpin (MAVProxy's spelling)
    udpout:127.0.0.1:14555  send to one address, read its replies
    tcp:127.0.0.1:5760    connect to a TCP server
    /dev/ttyUSB0,57600    serial port with baud rate (also serial:/dev/ttyUSB0:57600)

pymavlink's udpin connection answers only the last sender, which is wrong with several vehicles
on one port; `UdpInLink` keeps a system id -> address map and sends each vehicle's traffic to its
own address, and broadcasts (target None) to every address it has heard from.
"""

from __future__ import annotations

import contextlib
import select
import socket
import threading
from typing import Any

import dialect

_UDP_MAX_BYTES = 65535


def pack_message(mav: Any, msg: Any) -> bytes:
    """Pack msg with codec mav and advance the codec's sequence number.

    pymavlink's `msg.pack(mav)` leaves `mav.seq` alone (only `mav.send` advances it); a sender
    that packs itself must advance it, or every packet carries the same seq and receivers can
    no longer count losses."""
    data = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return data


class LinkError(ValueError):
    """A connection string that cannot be understood or opened."""


class Link:
    """A byte transport plus MAVLink parsing. Subclasses implement `_read_chunks` and `_write`."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self._parsers: dict[Any, Any] = {}
        self._peer_by_sysid: dict[int, Any] = {}
        self._lock = threading.Lock()
        self.bytes_in = 0
        self.bytes_out = 0
        self.closed = False

    def receive(self, timeout_s: float) -> list[Any]:
        """Messages parsed from whatever arrives within timeout_s (blocks at most that long)."""
        out = []
        for data, peer in self._read_chunks(timeout_s):
            self.bytes_in += len(data)
            parser = self._parsers.get(peer)
            if parser is None:
                parser = self._parsers[peer] = dialect.codec(0, 0)
            msgs = parser.parse_buffer(data) or []
            for msg in msgs:
                kind = msg.get_type()
                if kind == "BAD_DATA":
                    continue
                sysid = msg.get_srcSystem()
                # A system's address is where its heartbeat comes from: another component of
                # the same system id sending from elsewhere (the SITL's truth, component 158,
                # from the simulator's socket) must not take the route its commands go by.
                if kind == "HEARTBEAT" or sysid not in self._peer_by_sysid:
                    self._peer_by_sysid[sysid] = peer
                out.append(msg)
        return out

    def knows(self, sysid: int) -> bool:
        return sysid in self._peer_by_sysid

    def send(self, data: bytes, sysid: int | None) -> None:
        """Send packed bytes to one vehicle's address, or to every known peer when sysid is None."""
        with self._lock:
            self._write(data, sysid)
            self.bytes_out += len(data)

    @property
    def local_port(self) -> int:
        """The UDP/TCP port a socket link is bound to (what `udpin:127.0.0.1:0` was given)."""
        raise LinkError(f"{self.spec!r} is not a socket link: it has no local port")

    def close(self) -> None:
        self.closed = True

    def _read_chunks(self, timeout_s: float) -> list[tuple[bytes, Any]]:
        raise NotImplementedError

    def _write(self, data: bytes, sysid: int | None) -> None:
        raise NotImplementedError


def _host_port(rest: str, spec: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) < 65536:
        raise LinkError(f"{spec!r}: expected HOST:PORT after the scheme")
    return host or "0.0.0.0", int(port)


class _SocketLink(Link):
    def __init__(self, spec: str, sock: socket.socket) -> None:
        super().__init__(spec)
        self.sock = sock

    @property
    def local_port(self) -> int:
        return int(self.sock.getsockname()[1])

    def _wait_readable(self, timeout_s: float) -> bool:
        readable, _, _ = select.select([self.sock], [], [], timeout_s)
        return bool(readable)

    def close(self) -> None:
        super().close()
        self.sock.close()


class UdpInLink(_SocketLink):
    """Bound UDP socket; remembers each system's address."""

    def __init__(self, spec: str, host: str, port: int) -> None:
        # No SO_REUSEADDR: a second GCS binding the same port would silently take part of the
        # traffic; better it fails to start with a clear error.
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # A burst from 50 vehicles must not overflow the kernel buffer between two reads.
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise LinkError(f"{spec!r}: cannot bind {host}:{port}: {exc}") from exc
        super().__init__(spec, sock)
        self.address = sock.getsockname()

    def _read_chunks(self, timeout_s: float) -> list[tuple[bytes, Any]]:
        if not self._wait_readable(timeout_s):
            return []
        chunks: list[tuple[bytes, Any]] = []
        self.sock.setblocking(False)
        try:
            while len(chunks) < 256:
                data, addr = self.sock.recvfrom(_UDP_MAX_BYTES)
                chunks.append((data, addr))
        except (BlockingIOError, ConnectionRefusedError):
            pass
        except OSError:
            if not self.closed:
                raise
        return chunks

    def _write(self, data: bytes, sysid: int | None) -> None:
        if sysid is None:
            peers = set(self._peer_by_sysid.values())
        else:
            peer = self._peer_by_sysid.get(sysid)
            peers = {peer} if peer is not None else set()
        for peer in peers:
            # A vanished peer (ICMP unreachable) must not stop traffic to the others.
            with contextlib.suppress(OSError):
                self.sock.sendto(data, peer)


class UdpOutLink(_SocketLink):
    """UDP socket that sends to one fixed address and reads whatever comes back."""

    def __init__(self, spec: str, host: str, port: int) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("0.0.0.0", 0))
        super().__init__(spec, sock)
        self.remote = (host, port)

    def _read_chunks(self, timeout_s: float) -> list[tuple[bytes, Any]]:
        if not self._wait_readable(timeout_s):
            return []
        try:
            data, addr = self.sock.recvfrom(_UDP_MAX_BYTES)
        except (BlockingIOError, ConnectionRefusedError):
            return []
        return [(data, addr)]

    def _write(self, data: bytes, sysid: int | None) -> None:
        # Nobody listening yet is no error: UDP has no connection to lose.
        with contextlib.suppress(ConnectionRefusedError):
            self.sock.sendto(data, self.remote)


class TcpLink(_SocketLink):
    def __init__(self, spec: str, host: str, port: int) -> None:
        try:
            sock = socket.create_connection((host, port), timeout=5.0)
        except OSError as exc:
            raise LinkError(f"{spec!r}: cannot connect to {host}:{port}: {exc}") from exc
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        super().__init__(spec, sock)

    def _read_chunks(self, timeout_s: float) -> list[tuple[bytes, Any]]:
        if not self._wait_readable(timeout_s):
            return []
        data = self.sock.recv(_UDP_MAX_BYTES)
        if not data:
            self.closed = True
            return []
        return [(data, "tcp")]

    def _write(self, data: bytes, sysid: int | None) -> None:
        self.sock.sendall(data)


class SerialLink(Link):
    def __init__(self, spec: str, device: str, baud: int) -> None:
        import serial  # pyserial, installed with pymavlink

        super().__init__(spec)
        try:
            self.port = serial.Serial(device, baud, timeout=0)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{spec!r}: cannot open {device}: {exc}") from exc

    def _read_chunks(self, timeout_s: float) -> list[tuple[bytes, Any]]:
        readable, _, _ = select.select([self.port.fileno()], [], [], timeout_s)
        if not readable:
            return []
        data = self.port.read(self.port.in_waiting or 1)
        return [(data, "serial")] if data else []

    def _write(self, data: bytes, sysid: int | None) -> None:
        self.port.write(data)

    def close(self) -> None:
        super().close()
        self.port.close()


def parse_connection_string(spec: str) -> tuple[str, str, int]:
    """(kind, host_or_device, port_or_baud) for a connection string; raises LinkError."""
    text = spec.strip()
    scheme, sep, rest = text.partition(":")
    if sep and scheme in ("udpin", "udp"):
        return ("udpin", *_host_port(rest, spec))
    if sep and scheme == "udpout":
        return ("udpout", *_host_port(rest, spec))
    if sep and scheme == "tcp":
        return ("tcp", *_host_port(rest, spec))
    if sep and scheme == "serial":
        device, _, baud = rest.rpartition(":")
        text = f"{device},{baud}" if device else rest
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        device, _, baud = text.partition(",")
        baud = baud or "57600"
        if not baud.isdigit():
            raise LinkError(f"{spec!r}: baud rate {baud!r} is not a number")
        return ("serial", device, int(baud))
    raise LinkError(
        f"{spec!r}: unknown connection string; use udpin:HOST:PORT, udpout:HOST:PORT, "
        "tcp:HOST:PORT or /dev/ttyX,BAUD"
    )


def open_link(spec: str) -> Link:
    """Open the transport a connection string names. Raises LinkError with the reason."""
    kind, where, number = parse_connection_string(spec)
    if kind == "udpin":
        return UdpInLink(spec, where, number)
    if kind == "udpout":
        return UdpOutLink(spec, where, number)
    if kind == "tcp":
        return TcpLink(spec, where, number)
    return SerialLink(spec, where, number)
