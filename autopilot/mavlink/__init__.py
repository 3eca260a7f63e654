"""The autopilot's MAVLink endpoint: what MAVSDK, MAVProxy, QGroundControl and our GCS see.

endpoint.py ties together: links (per-peer parsing and signing), streams (rates on the vehicle
clock), telemetry (message builders), commands, params_protocol, mission_protocol, offboard
(SET_POSITION_TARGET_*), mocap (external pose input), neighbors (US_NEIGHBOR_LIST), units (the one
MAVLink <-> SI converter) and geo (arena NED <-> WGS84).
"""

from autopilot.mavlink.endpoint import MavlinkEndpoint
from autopilot.mavlink.geo import GeodeticOrigin

__all__ = ["GeodeticOrigin", "MavlinkEndpoint"]
