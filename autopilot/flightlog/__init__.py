"""The onboard flight log: what the autopilot sensed, estimated, commanded and decided, at full
rate, one self-describing binary file per flight (docs/flightlog.md).

    writer = FlightLogWriter(path, params_snapshot)   # or FlightRecorder(dir, sysid).update(...)
    writer.write_sensors(frame); writer.write_nav(nav); writer.write_setpoint(t_us, sp)
    writer.write_actuators(act); writer.write_event(event); writer.write_params(t_us, {...})
    writer.close()
    log = read_flight_log(path); log["nav"]["pos_ned_m"]  # numpy structured arrays
"""

from autopilot.flightlog.reader import FlightLog, FlightLogError, read_flight_log
from autopilot.flightlog.recorder import FlightRecorder, flight_log_name, next_flight_log_path
from autopilot.flightlog.writer import FlightLogWriter

__all__ = [
    "FlightLog",
    "FlightLogError",
    "FlightLogWriter",
    "FlightRecorder",
    "flight_log_name",
    "next_flight_log_path",
    "read_flight_log",
]
