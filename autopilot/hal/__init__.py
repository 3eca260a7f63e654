"""The hardware abstraction boundary: sensor frames up, actuator frames down.

The same frames travel over loopback UDP in SITL (lockstep) and over a serial port from the MCU
board on the real helicopter; `codec` is their one wire format.
"""

from autopilot.hal.frames import ActuatorFrame, SensorFrame

__all__ = ["ActuatorFrame", "SensorFrame"]
