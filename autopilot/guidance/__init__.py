"""Guidance: the pure trajectory side of the commander.

trajectory (straight legs with a speed profile, heading planner), maneuvers (hold, go-to, takeoff,
land, return), mission (mission item execution), manual (stick modes), offboard (setpoint stream
rules), land_detector, params (GUIDANCE_PARAMS and their SI view). No clocks, sockets or threads.
"""

from autopilot.guidance.params import GUIDANCE_PARAMS, GuidanceConfig

__all__ = ["GUIDANCE_PARAMS", "GuidanceConfig"]
