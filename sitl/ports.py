"""Where SITL's processes meet: per-vehicle UDP ports (vehicle with system id i uses BASE + i)."""

from __future__ import annotations

import socket

HAL_PORT_BASE = 4560  # PX4's simulator port: the world sends sensor frames to 4560 + i
MAVLINK_PORT_BASE = 18570  # PX4 SITL's vehicle port: the autopilot's own MAVLink socket
GCS_PORT = 14550  # QGC, MAVProxy and our GCS listen here
MAVSDK_PORT = 14540  # MAVSDK's convention, udpin://0.0.0.0:14540
DEFAULT_GCS_PORTS = (GCS_PORT, MAVSDK_PORT)


class PortInUse(OSError):
    """A port SITL needs is held by another process (another SITL, a leftover autopilot)."""


def check_ports_free(ports: dict[str, tuple[str, int]]) -> None:
    """Raise PortInUse naming the first of ports (what, e.g. "vehicle 1: HAL port" -> (host,
    port)) that cannot be bound exclusively now, as its autopilot will bind it. A check before
    the autopilots start, so that a second SITL on busy ports stops at once instead of waiting
    for answers that never come; the autopilots' own exclusive binds close the window after it."""
    for what, (host, port) in ports.items():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind((host, port))
            except OSError as exc:
                raise PortInUse(
                    exc.errno,
                    f"{what} {port} is in use on {host} ({exc.strerror}): another SITL or "
                    "autopilot holds it; choose other ports with --hal-port-base / "
                    "--mavlink-port-base",
                ) from None
