"""The shared pure layer: what the vehicle, the simulator and the ground station all need.

Geodesy (arena NED <-> WGS-84), rotations and quaternions, physical constants and the flight
modes' identities (names and MAVLink custom-mode numbers). Pure functions and values; it imports
numpy and the standard library only, and nothing else of ours, so that the GCS may use it
without importing the autopilot (the layer rules are a test: tests/unit/test_layers.py).
"""
