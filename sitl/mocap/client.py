"""Motion capture through libmotioncapture (the `motioncapture` package, extra `mocap`): the
relay's live feed from a real system, and the same client reading an emulated NatNet server in SITL.

`LibMotionCapture` is a MocapSource: a reader thread blocks in the library's waitForNextFrame()
(which releases the GIL), notes each frame's arrival on the injected clock and queues the tracked
rigid bodies; poll() runs them through a BodyMonitor (bodies file: names -> sysids, arena frame,
checks) and returns the good samples. The Python binding gives neither the frame number nor the
camera timestamp, so a pose is stamped arrival - the bodies file's latency_ms.

`NatNetLoop` wraps the world's SimulatedMocap for SITL: each simulated capture is sent as one
NatNet frame by an emulated Motive server (sitl.mocap.natnet), read back by the real client and
checked by the monitor, one frame at a time, so the run stays deterministic. NatNet data is
multicast: this runs only where the multicast route goes through loopback (a network namespace
set up for it, as the tests do), never onto a real network.
"""

from __future__ import annotations

import queue
import socket
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from sitl.mocap.bodies import BodiesConfig, BodyMonitor, load_bodies
from sitl.mocap.natnet import DEFAULT_MULTICAST_GROUP, NatNetServer, RigidBodyPose
from sitl.mocap.sample import MocapSample, MocapSource
from sitl.sensors import validate

SYSTEMS = ("optitrack", "vicon", "qualisys", "vrpn")
FRAME_WAIT_S = 5.0  # NatNetLoop: one frame through loopback takes well under a millisecond

Frame = dict[str, tuple[np.ndarray, np.ndarray]]  # rigid-body name -> (position, quat x y z w)


def library_config(system: str, host: str, **options: str) -> dict[str, str]:
    """The key/value configuration libmotioncapture's connect() takes for a system."""
    if system not in SYSTEMS:
        raise ValueError(f"mocap system {system!r} is not one of {', '.join(SYSTEMS)}")
    cfg = {"hostname": host}
    cfg.update({k: str(v) for k, v in options.items()})
    return cfg


def connect_library(system: str, cfg: dict[str, str]) -> Any:
    try:
        import motioncapture
    except ImportError as exc:
        raise RuntimeError(
            "the motioncapture package is not installed: pip install 'ultraswarm[mocap]'"
        ) from exc
    try:
        return motioncapture.connect(system, cfg)
    except RuntimeError as exc:
        raise RuntimeError(f"{system} at {cfg.get('hostname')}: {exc}") from exc


def _read_frame(mocap: Any) -> Frame:
    frame: Frame = {}
    for name, body in mocap.rigidBodies.items():
        r = body.rotation
        frame[str(name)] = (
            np.array(body.position, dtype=float),
            np.array([r.x, r.y, r.z, r.w], dtype=float),
        )
    return frame


class LibMotionCapture:
    """A MocapSource reading a motion-capture system through libmotioncapture.

    mocap: a connected library object (connect_library); clock_us: the relay's clock."""

    def __init__(self, mocap: Any, bodies: BodiesConfig, clock_us: Callable[[], int]) -> None:
        self.monitor = BodyMonitor(bodies)
        self.clock_us = clock_us
        self.frames = 0
        self.error = ""
        self._mocap = mocap
        self._queue: queue.SimpleQueue[tuple[int, Frame]] = queue.SimpleQueue()
        self._stop = threading.Event()
        # Daemon: waitForNextFrame() cannot be interrupted, and a silent system must not keep
        # the relay process alive.
        self._thread = threading.Thread(target=self._read, name="mocap-reader", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                self._mocap.waitForNextFrame()
                arrival = self.clock_us()
                frame = _read_frame(self._mocap)
            except RuntimeError as exc:  # the library's errors (socket closed, bad packet)
                self.error = str(exc)
                return
            self._queue.put((arrival, frame))

    def next_frame(self, timeout_s: float) -> tuple[int, Frame]:
        """The next frame read (arrival t_us, bodies); queue.Empty after timeout_s."""
        return self._queue.get(timeout=timeout_s)

    def poll(self, t_us: int) -> list[MocapSample]:
        validate.integer("t_us", t_us)
        out: list[MocapSample] = []
        while True:
            try:
                arrival, frame = self._queue.get_nowait()
            except queue.Empty:
                return out
            self.frames += 1
            out.extend(self.monitor.frame(arrival, frame))

    def close(self) -> None:
        self._stop.set()


def multicast_stays_local(group: str = DEFAULT_MULTICAST_GROUP) -> bool:
    """Whether datagrams to the group stay on this host: loopback is the only interface (a
    network namespace of its own), or the route to the group picks a loopback source. No packet
    is sent."""
    if all(name == "lo" for _index, name in socket.if_nameindex()):
        return True
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect((group, 1511))
        except OSError:
            return False
        return bool(probe.getsockname()[0].startswith("127."))


class NatNetLoop:
    """The world's mocap through NatNet and libmotioncapture (a MocapSource for the relay).

    inner: the world's SimulatedMocap (its poll() gives the captures as they are delivered);
    bodies: the bodies file (every vehicle of the world must be listed); data_port: a free UDP
    port for the frames."""

    def __init__(
        self, inner: MocapSource, bodies: BodiesConfig, data_port: int,
        version: tuple[int, int] = (3, 1), latency_us: int = 0,
    ) -> None:  # fmt: skip
        if not multicast_stays_local():
            raise RuntimeError(
                "NatNet multicast would leave this host: run inside a network namespace whose "
                "loopback carries multicast (ip link set lo multicast on; "
                "ip route add 224.0.0.0/4 dev lo)"
            )
        self.inner, self.bodies = inner, bodies
        self._latency_us = latency_us
        self._name_of = {sysid: name for name, sysid in bodies.sysid_by_name.items()}
        ids = sorted(self._name_of)
        self._ids = {sysid: k + 1 for k, sysid in enumerate(ids)}  # Motive's streaming ids
        self.server = NatNetServer(
            [(self._ids[s], self._name_of[s]) for s in ids], data_port, version=version
        )
        mocap = connect_library(
            "optitrack",
            library_config("optitrack", "127.0.0.1", port_command=str(self.server.command_port)),
        )
        self._arrival_us = 0
        self.client = LibMotionCapture(mocap, bodies, lambda: self._arrival_us)

    def poll(self, t_us: int) -> list[MocapSample]:
        out: list[MocapSample] = []
        captures: dict[int, list[MocapSample]] = {}
        for s in self.inner.poll(t_us):
            captures.setdefault(s.capture_t_us, []).append(s)
        for capture_t_us, samples in captures.items():
            seen = {s.sysid: s for s in samples}
            poses = []
            for sysid, body_id in self._ids.items():
                sample = seen.get(sysid)
                if sample is None:  # markers lost: Motive sends the body untracked
                    poses.append(RigidBodyPose(body_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0),
                                               tracked=False))  # fmt: skip
                    continue
                position, quat = self.bodies.frame.from_ned(sample.pos_ned_m, sample.q_ned_frd)
                poses.append(RigidBodyPose(body_id, tuple(position), tuple(quat)))
            # The relay's arrival clock: the capture as the simulated system delivers it.
            self._arrival_us = capture_t_us + self._latency_us
            self.server.send_frame(poses, capture_t_us, self._arrival_us)
            try:
                arrival, frame = self.client.next_frame(FRAME_WAIT_S)
            except queue.Empty:
                raise RuntimeError(
                    f"NatNet frame {self.server.frames_sent - 1} was not read back within "
                    f"{FRAME_WAIT_S} s ({self.client.error or 'no error from the client'})"
                ) from None
            self.client.frames += 1
            out.extend(self.client.monitor.frame(arrival, frame))
        return out

    def close(self) -> None:
        self.client.close()
        self.server.close()


def natnet_feed(scenario: Any) -> Callable[[Any], NatNetLoop] | None:
    """The World's mocap_feed for a scenario whose mocap.feed is "natnet" (else None): its
    simulated captures through the NatNet loop, with the scenario's bodies file."""
    if scenario.mocap_feed != "natnet":
        return None
    bodies = load_bodies(scenario.mocap_bodies)
    missing = {v.sysid for v in scenario.vehicles} - set(bodies.sysid_by_name.values())
    if missing:
        raise ValueError(f"{scenario.mocap_bodies}: no body for vehicle(s) {sorted(missing)}")

    def wrap(inner: Any) -> NatNetLoop:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            data_port = int(probe.getsockname()[1])
        latency_us = round(inner.config.latency_s * 1e6)
        return NatNetLoop(inner, bodies, data_port, latency_us=latency_us)

    return wrap
