"""Where SITL's processes meet: per-vehicle UDP ports (vehicle with system id i uses BASE + i)."""

HAL_PORT_BASE = 4560  # PX4's simulator port: the world sends sensor frames to 4560 + i
MAVLINK_PORT_BASE = 18570  # PX4 SITL's vehicle port: the autopilot's own MAVLink socket
GCS_PORT = 14550  # QGC, MAVProxy and our GCS listen here
MAVSDK_PORT = 14540  # MAVSDK's convention, udpin://0.0.0.0:14540
DEFAULT_GCS_PORTS = (GCS_PORT, MAVSDK_PORT)
