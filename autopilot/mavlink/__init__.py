"""The autopilot's MAVLink endpoint: what MAVSDK, MAVProxy, QGroundControl and our GCS see.

endpoint.py ties together: links (per-peer parsing and signing), streams (rates on the vehicle
clock), telemetry (message builders), commands, params_protocol, mission_protocol, offboard
(SET_POSITION_TARGET_*), mocap (external pose input), neighbors (US_NEIGHBOR_LIST), units (the one
MAVLink <-> SI converter); arena NED <-> WGS84 is flightcore.geodesy.
"""

from autopilot.mavlink.endpoint import MavlinkEndpoint

__all__ = ["MavlinkEndpoint"]
