"""A ground station for in-process vehicles: what design/ says to a vehicle it flies, in
MAVLink, as any ground station would (heartbeats, arm, take off, offboard setpoints), and what it
hears back (armed, custom mode, status texts). Time is the world's: the caller passes t_us.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import dialect
from dialect import mavlink
from flightcore.modes import FlightMode

GCS_PEER = "design-gcs"
HEARTBEAT_PERIOD_US = 1_000_000
POS_ONLY = (  # SET_POSITION_TARGET type mask: position and yaw
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
VEL_ONLY = (  # velocity and yaw
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


class InProcessGcs:
    """vehicle: anything with receive_mavlink(data, peer) and take_outgoing()."""

    def __init__(self, vehicle, sysid: int = 1) -> None:
        self.vehicle = vehicle
        self.sysid = sysid
        self.mav = dialect.codec(246, 191)
        self.parser = dialect.codec(0, 0)
        self.armed = False
        self.custom_mode = 0
        self.texts: list[tuple[int, str]] = []
        self._last_hb: int | None = None

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.vehicle.receive_mavlink(msg.pack(self.mav), GCS_PEER)

    def poll(self, t_us: int) -> None:
        """Read what the vehicle sent; send a heartbeat when one is due."""
        for _peer, data in self.vehicle.take_outgoing():
            msgs: list[Any] = self.parser.parse_buffer(data) or []
            for m in msgs:
                kind = m.get_type()
                if kind == "HEARTBEAT" and m.get_srcSystem() == self.sysid:
                    self.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                    self.custom_mode = int(m.custom_mode)
                elif kind == "STATUSTEXT":
                    self.texts.append((t_us, str(m.text)))
        if self._last_hb is None or t_us - self._last_hb >= HEARTBEAT_PERIOD_US:
            self._last_hb = t_us
            self.send(
                self.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS,
                    mavlink.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink.MAV_STATE_ACTIVE,
                )
            )

    def said(self, text: str) -> int | None:
        """When the vehicle first said text (a STATUSTEXT containing it), or None."""
        return next((t for t, x in self.texts if text in x), None)

    def _command(self, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.send(self.mav.command_long_encode(self.sysid, 1, command, 0, *p))

    def arm(self) -> None:
        self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def takeoff(self, alt_m: float) -> None:
        self._command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt_m)

    def offboard_mode(self) -> None:
        # The whole custom_mode number: a small param2 with a bare base mode reads as
        # ArduCopter's layout in the air (docs/mavlink_contract.md).
        self._command(
            mavlink.MAV_CMD_DO_SET_MODE,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            FlightMode.OFFBOARD.custom_mode,
        )

    @property
    def in_offboard(self) -> bool:
        return self.custom_mode == FlightMode.OFFBOARD.custom_mode

    def position_target(self, t_us: int, pos_ned_m: np.ndarray, yaw_rad: float) -> None:
        self._target(t_us, POS_ONLY, pos_ned_m, np.zeros(3), yaw_rad)

    def velocity_target(self, t_us: int, vel_ned_mps: np.ndarray, yaw_rad: float) -> None:
        self._target(t_us, VEL_ONLY, np.zeros(3), vel_ned_mps, yaw_rad)

    def _target(
        self, t_us: int, mask: int, pos_ned_m: np.ndarray, vel_ned_mps: np.ndarray, yaw_rad: float
    ) -> None:
        p, v = [float(x) for x in pos_ned_m], [float(x) for x in vel_ned_mps]
        self.send(
            self.mav.set_position_target_local_ned_encode(
                t_us // 1000,
                self.sysid,
                1,
                mavlink.MAV_FRAME_LOCAL_NED,
                mask,
                p[0],
                p[1],
                p[2],
                v[0],
                v[1],
                v[2],
                0.0,
                0.0,
                0.0,
                float(yaw_rad),
                0.0,
            )
        )


class RecordedVehicle:
    """The in-process vehicle with its own flight log, recorded as the process shell records it
    (autopilot.runtime.flight_recorder: one log per flight, arming to disarming, under log_dir);
    without a log_dir, the vehicle alone. What the lockstep link and the ground station use."""

    def __init__(self, vehicle, log_dir: Path | None) -> None:
        from autopilot.runtime import flight_recorder

        self.vehicle = vehicle
        self.recorder = flight_recorder(log_dir, vehicle)

    def step(self, frame):
        act = self.vehicle.step(frame)
        step = self.vehicle.last_step
        if self.recorder is not None and step is not None:
            self.recorder.record(step, self.vehicle.params_view)
        return act

    def receive_mavlink(self, data: bytes, peer: object) -> None:
        self.vehicle.receive_mavlink(data, peer)

    def take_outgoing(self):
        return self.vehicle.take_outgoing()

    def close(self) -> None:
        self.vehicle.close()
        if self.recorder is not None:
            self.recorder.close()
