"""Run inside a loopback-multicast network namespace (tests/netns.py): an emulated Motive server
streams moving bodies over NatNet, the relay service reads them through libmotioncapture on the
wall clock and sends ATT_POS_MOCAP and US_NEIGHBOR_LIST to a UDP socket standing for the
vehicles. Then heli2 is renamed, heli1 jumps, heli3 goes missing. Prints one JSON object.

    python tests/contract/natnet_relay_check.py BODIES_TOML FRAMES
"""

from __future__ import annotations

import json
import math
import socket
import sys
import time

import numpy as np

import dialect
from sitl.mocap.bodies import load_bodies
from sitl.mocap.client import LibMotionCapture, connect_library, library_config
from sitl.mocap.natnet import NatNetServer, RigidBodyPose
from sitl.mocap.service import RelayService, wall_clock_us

RATE_HZ = 120.0


def main() -> None:
    bodies = load_bodies(sys.argv[1])
    frames = int(sys.argv[2])
    names = {1: "heli1", 2: "heli2", 3: "heli3"}
    vehicles = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicles.bind(("127.0.0.1", 0))
    vehicles.setblocking(False)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        data_port = probe.getsockname()[1]
    # Motive ids 11.. and the bodies file's sysids: 1 heli1, 2 heli2, 3 heli3
    server = NatNetServer([(10 + i, n) for i, n in names.items()] + [(20, "heli2_new")], data_port)
    mocap = connect_library(
        "optitrack", library_config("optitrack", "127.0.0.1", port_command=str(server.command_port))
    )
    source = LibMotionCapture(mocap, bodies, wall_clock_us)
    dest = vehicles.getsockname()
    service = RelayService(source, {i: dest for i in names}, wall_clock_us)
    sent_at: dict[tuple[float, float, float], int] = {}  # NED position (float32) -> send time
    received = {"ATT_POS_MOCAP": 0, "US_NEIGHBOR_LIST": 0}
    e2e_us: list[int] = []
    neighbor_counts: list[int] = []
    parser = dialect.codec(0, 0)
    start = time.monotonic()
    for k in range(frames):
        t = k / RATE_HZ
        poses, expected = [], {}
        for sysid in names:
            if sysid == 3 and k >= frames // 2:
                continue  # heli3's markers are lost: not in the frame at all
            n, e, d = 1.0 * math.cos(t + sysid), 1.0 * math.sin(t + sysid), -1.0 - 0.1 * sysid
            if sysid == 1 and k == frames * 3 // 4:
                n += 2.0  # a jump of 2 m in one frame (swapped markers)
            yaw = 0.3 * t
            q_ned = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            position, quat = bodies.frame.from_ned(np.array([n, e, d]), q_ned)
            body_id = 10 + sysid
            if sysid == 2 and k >= frames // 2:
                body_id = 20  # renamed in Motive: heli2 is gone, heli2_new is unknown
            poses.append(RigidBodyPose(body_id, tuple(position), tuple(quat)))
            expected[sysid] = np.array([n, e, d])
        now = wall_clock_us()
        server.send_frame(poses, now, now)
        for sysid, p in expected.items():
            sent_at[(sysid, *np.round(p, 3))] = now
        deadline = start + (k + 1) / RATE_HZ
        # Each frame is read before the next is sent: the library keeps only the newest of a
        # burst, and a frame skipped under load would make the flags below a matter of luck.
        read_by = time.monotonic() + 1.0
        while source.frames <= k and time.monotonic() < read_by:
            service.step()
            time.sleep(0.0002)
        while time.monotonic() < deadline:
            service.step()
            while True:
                try:
                    data = vehicles.recv(65535)
                except BlockingIOError:
                    break
                arrival = wall_clock_us()
                for msg in parser.parse_buffer(data) or []:
                    kind = msg.get_type()
                    if kind in received:
                        received[kind] += 1
                    if kind == "US_NEIGHBOR_LIST":
                        neighbor_counts.append(msg.count)
                    if kind == "ATT_POS_MOCAP":
                        key = (round(msg.x, 3), round(msg.y, 3), round(msg.z, 3))
                        for sysid in names:
                            t0 = sent_at.get((sysid, *key))
                            if t0 is not None:
                                e2e_us.append(arrival - t0)
                                break
            time.sleep(0.0005)
    mon = source.monitor
    result = {
        "received": received,
        "stats": {n: vars(s) | {"rate_hz": s.rate_hz()} for n, s in mon.stats.items()},
        "unknown": mon.unknown,
        "events": [[t, n, w] for t, n, w in mon.events],
        "links": [vars(link) for link in service.pose_links()],
        "e2e_ms": np.percentile(np.array(e2e_us) / 1000.0, [50, 95]).tolist() if e2e_us else [],
        "e2e_count": len(e2e_us),
        "neighbor_counts": sorted(set(neighbor_counts)),
        "frames_read": source.frames,
    }
    print(json.dumps(result))
    server.close()


if __name__ == "__main__":
    main()
