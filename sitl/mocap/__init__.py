"""Motion capture for the SITL world and the arena: simulated and replayed mocap feeds, the
recording format, and the tracking relay that serves each vehicle its pose and its neighbours.

    mocap = SimulatedMocap(MocapConfig(), seed=7)           # world: mocap.observe(t_us, truths)
    mocap.observe_poses(t_us, sysids, pos, q)               # the same from (N, 3), (N, 4) arrays
    relay = TrackingRelay(mocap, RelayConfig(), seed=11)    # world: relay.tick(t_us) -> packets
    RelayService(...)                                       # the same relay on a UDP socket
    ReplayMocap(path), UdpCsvMocap(...)                     # recorded and live arena feeds
    LibMotionCapture(connect_library(...), bodies, clock)    # a mocap system (sitl.mocap.client)

sitl.mocap.bodies holds the bodies file and the monitor that flags bad bodies, sitl.mocap.natnet
an emulated OptiTrack Motive for the tests.
"""

from sitl.mocap.recording import MocapCsvWriter, ReplayMocap, read_mocap_csv
from sitl.mocap.relay import (
    NEIGHBORS_PER_MESSAGE,
    RELAY_COMPID,
    RELAY_SYSID,
    RelayConfig,
    RelayStats,
    TrackingRelay,
)
from sitl.mocap.sample import MocapSample, MocapSource
from sitl.mocap.simulated import MocapConfig, SimulatedMocap
from sitl.mocap.tracks import Track, TrackView
from sitl.mocap.udp_source import UdpCsvMocap

__all__ = [
    "NEIGHBORS_PER_MESSAGE",
    "RELAY_COMPID",
    "RELAY_SYSID",
    "MocapConfig",
    "MocapCsvWriter",
    "MocapSample",
    "MocapSource",
    "RelayConfig",
    "RelayStats",
    "ReplayMocap",
    "SimulatedMocap",
    "Track",
    "TrackView",
    "TrackingRelay",
    "UdpCsvMocap",
    "read_mocap_csv",
]
