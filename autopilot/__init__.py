"""The UltraSwarm autopilot: one process per helicopter.

Pure core (estimation/, control/, guidance/ and the mode logic) called by a thin runtime that wires
HAL -> estimator -> guidance -> controller -> HAL and serves MAVLink. Never imports sitl, gcs,
jsbsim or rerun.
"""
