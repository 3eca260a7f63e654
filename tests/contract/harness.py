"""An in-process vehicle and a MAVLink ground station for the contract tests.

The vehicle rests on the arena floor: noisy IMU (seeded), magnetometer, sonar, and a mocap pose
from the tracking relay (sysid 251) before each HAL frame, as the SITL world sends them. Until
autopilot.control lands, a small controller double stands in for CascadedPid: the contract tests
judge the MAVLink side, not the control law.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from pathlib import Path
from typing import Any

import numpy as np

import dialect
from autopilot.control import ControllerBase, DemandBatch, NavBatch, SetpointBatch
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.vehicle import Vehicle, VehicleConfig, VehicleCore
from dialect import mavlink
from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.geodesy import GeodeticOrigin

FRAME_US = 2_500  # 400 Hz HAL
ORIGIN = GeodeticOrigin(47.3977, 8.5456, 488.0)
MAG_NED_GAUSS = np.array([0.21, 0.014, 0.43])  # Zurich-like field
REST_POS_NED_M = np.array([0.5, -0.25, -0.06])  # skids on the floor, CG 6 cm up
RELAY_SYSID = 251
RELAY_PEER = ("127.0.0.1", 14600)


class HoverController(ControllerBase):
    """Controller double: a collective of 0.6 of hover while flying, no yaw, no cyclic. It has
    CascadedPid's interface and nothing of its law."""

    def __init__(self, _params: object) -> None:
        self.n = 1
        self.resets = 0
        self.updates = 0

    def reset(self, rows: np.ndarray | None = None) -> None:
        self.resets += 1

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> DemandBatch:
        self.updates += 1
        lift = np.where(setpoints.idle, 0.0, 0.6)
        return DemandBatch(lift, np.zeros(1), np.zeros(1), np.zeros(1))


def contract_core() -> VehicleCore:
    """The flight estimator and commander with the controller double. The contract tests judge
    the MAVLink side; the flight controller is exercised by the SITL tests (and by the runtime
    test, which starts the real process with the default core)."""
    from autopilot.commander import COMMANDER_PARAMS, Commander
    from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter

    return VehicleCore(
        (*ESTIMATION_PARAMS, *COMMANDER_PARAMS), NavigationFilter, HoverController, Commander
    )


class Gcs:
    """A ground station: packs with its own identity, parses what the vehicle sends to it."""

    def __init__(
        self,
        vehicle: Vehicle,
        sysid: int = 245,
        compid: int = 190,
        peer: Hashable = ("127.0.0.1", 14540),
    ) -> None:
        self.vehicle = vehicle
        self.mav = dialect.codec(sysid, compid)
        self.rx = dialect.codec(sysid, compid)
        self.peer = peer
        self.inbox: list[mavlink.MAVLink_message] = []

    def send(self, msg: mavlink.MAVLink_message, trusted: bool = False) -> None:
        self.vehicle.receive_mavlink(msg.pack(self.mav), self.peer, trusted)

    def send_raw(self, data: bytes) -> None:
        self.vehicle.receive_mavlink(data, self.peer)

    def collect(self) -> list[mavlink.MAVLink_message]:
        """Parse what the vehicle queued for us (ours and broadcast) into the inbox."""
        for peer, data in self.vehicle.take_outgoing():
            if peer in (self.peer, None):
                self.inbox.extend(self.rx.parse_buffer(data) or [])
        return self.inbox

    def take(self, kind: str | None = None) -> list[Any]:
        self.collect()
        if kind is None:
            out, self.inbox = self.inbox, []
            return out
        out = [m for m in self.inbox if m.get_type() == kind]
        self.inbox = [m for m in self.inbox if m.get_type() != kind]
        return out

    def texts(self) -> list[str]:
        """STATUSTEXTs received, chunked ones (same non-zero id) joined."""
        out: list[str] = []
        ids: dict[int, int] = {}
        for m in self.take("STATUSTEXT"):
            if m.id and m.id in ids:
                out[ids[m.id]] += m.text
                continue
            if m.id:
                ids[m.id] = len(out)
            out.append(m.text)
        return out

    def command_long(
        self, command: int, *params: float, target=(1, 1), confirmation: int = 0
    ) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.send(self.mav.command_long_encode(target[0], target[1], command, confirmation, *p))

    def ack(self, command: int) -> Any:
        acks = [m for m in self.take("COMMAND_ACK") if m.command == command]
        assert len(acks) == 1, f"expected one COMMAND_ACK for {command}, got {acks}"
        return acks[0]


class RestingWorld:
    """Synthetic sensor frames of a vehicle resting on the floor, plus the relay's mocap."""

    def __init__(
        self, vehicle: Vehicle, seed: int = 7, mocap: bool = True, yaw_rad: float = 0.0
    ) -> None:
        self.vehicle = vehicle
        self.rng = np.random.default_rng(seed)
        self.t_us = 0
        self.frame = 0
        self.mocap = mocap
        self.relay = dialect.codec(RELAY_SYSID, 1)
        self.acts: list[ActuatorFrame] = []
        # Heading yaw_rad, level: the relay's attitude and the field seen in body axes.
        self.relay_q = [math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)]
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        self.mag_frd_gauss = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ MAG_NED_GAUSS

    def sensor_frame(self) -> SensorFrame:
        rng = self.rng
        return SensorFrame(
            t_us=self.t_us,
            frame=self.frame,
            gyro_frd_radps=rng.normal(0.0, 0.002, 3),
            accel_frd_mps2=np.array([0.0, 0.0, -STANDARD_GRAVITY_MPS2]) + rng.normal(0.0, 0.02, 3),
            mag_frd_gauss=self.mag_frd_gauss + rng.normal(0.0, 0.002, 3)
            if self.frame % 4 == 0
            else None,
            sonar_range_m=0.06 + rng.normal(0.0, 0.005) if self.frame % 40 == 0 else None,
            rotor_speed_radps=(0.0, 0.0),
            battery_voltage_v=11.8,
            battery_current_a=0.4,
        )

    def run_s(self, seconds: float) -> None:
        for _ in range(round(seconds * 1e6 / FRAME_US)):
            self.t_us += FRAME_US
            self.frame += 1
            if self.mocap and self.frame % 4 == 0:  # 100 Hz mocap, sent before the HAL frame
                pos = REST_POS_NED_M + self.rng.normal(0.0, 0.001, 3)
                msg = self.relay.att_pos_mocap_encode(self.t_us, self.relay_q, *pos)
                # The relay's host is trusted, as the runtime's default trusted host is.
                self.vehicle.receive_mavlink(msg.pack(self.relay), RELAY_PEER, trusted=True)
            self.acts.append(self.vehicle.step(self.sensor_frame()))


def make_vehicle(params_path: Path | None = None, sysid: int = 1) -> Vehicle:
    return Vehicle(
        VehicleConfig(sysid=sysid, origin=ORIGIN, params_path=params_path), core=contract_core()
    )
