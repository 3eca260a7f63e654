"""Run inside a loopback-multicast network namespace (tests/netns.py): `ultraswarm relay --mocap
optitrack` as a user starts it, against an emulated Motive on the default command port, for
3 s after its first pose arrives (the process takes its time to start); then SIGINT. Prints
the relay's output, then 'received N' (its ATT_POS_MOCAP here).

    python tests/contract/natnet_cli_check.py BODIES_TOML
"""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import time

import dialect
from sitl.mocap.bodies import load_bodies
from sitl.mocap.natnet import NatNetServer, RigidBodyPose

bodies = load_bodies(sys.argv[1])
vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
vehicle.bind(("127.0.0.1", 0))
vehicle.settimeout(0.001)
server = NatNetServer([(1, "heli1")], 1511, command_port=1510)  # Motive's defaults
relay = subprocess.Popen(
    [sys.executable, "-m", "ultraswarm", "relay", "--mocap", "optitrack", "--host", "127.0.0.1",
     "--bodies", sys.argv[1], "--dest", f"1=127.0.0.1:{vehicle.getsockname()[1]}",
     "--report-s", "1"],
    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    # SIGINT as a terminal's Ctrl-C delivers it, even when this runs from a background job
    # (which starts with SIGINT ignored, and the ignore is inherited)
    preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
)  # fmt: skip
parser = dialect.codec(0, 0)
received = 0
start = time.monotonic()
first: float | None = None
k = 0
while time.monotonic() - start < 30.0 and (first is None or time.monotonic() - first < 3.0):
    t = k / 120.0
    position, quat = bodies.frame.from_ned([math.cos(t), math.sin(t), -1.0], [1.0, 0, 0, 0])
    now = time.monotonic_ns() // 1000
    server.send_frame([RigidBodyPose(1, tuple(position), tuple(quat))], now, now)
    k += 1
    end = start + k / 120.0
    while time.monotonic() < end:
        try:
            data = vehicle.recv(65535)
        except TimeoutError:
            continue
        received += sum(m.get_type() == "ATT_POS_MOCAP" for m in parser.parse_buffer(data) or [])
        if received and first is None:
            first = time.monotonic()
relay.send_signal(signal.SIGINT)
out, _ = relay.communicate(timeout=10)
server.close()
print(out)
print(f"received {received}")
