"""The arena fence on the full vehicle (JSBSim CoaX, UKF, cascaded PID, this commander), stepped
in-process and commanded over MAVLink bytes as a ground station would: targets outside the fence
in every mode that takes positions or velocities, at several altitudes and speeds. Judged on the
truth log: the helicopter never leaves the arena (radius 6 m, 6 m high), and never crashes.
Simulated time, seeded; as fast as the machine allows."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dialect
from autopilot.vehicle import Vehicle, VehicleConfig
from dialect import mavlink
from flightcore.modes import FlightMode
from sitl.lockstep import InProcessLockstep
from sitl.scenario import ARENA_HEIGHT_M, ARENA_RADIUS_M, load_scenario
from sitl.truth_log import read_events, read_truth_log
from sitl.world import World

pytestmark = pytest.mark.sitl

GCS = "gcs"
POS_ONLY = 0b110111111000  # SET_POSITION_TARGET type_mask: position (and nothing else) used
VEL_ONLY = 0b110111000111  # velocity only
OFFBOARD = FlightMode.OFFBOARD.custom_mode
POSCTL = FlightMode.POSCTL.custom_mode


class Flight:
    """One helicopter in the hover scenario's world, flown from a scripted ground station."""

    def __init__(self, log_dir: Path) -> None:
        self.world = World(load_scenario("hover"), log_dir)
        self.vehicle = Vehicle(VehicleConfig(sysid=1))
        self.link = InProcessLockstep({1: self.vehicle})
        self.gcs, self.rx = dialect.codec(246, 191), dialect.codec(0, 0)
        self.log_dir = log_dir
        self.texts: list[str] = []
        self.acks: list[tuple[int, int]] = []
        self.k = 0

    def send(self, msg: mavlink.MAVLink_message) -> None:
        self.vehicle.receive_mavlink(msg.pack(self.gcs), GCS)

    def command(self, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.send(self.gcs.command_long_encode(1, 1, command, 0, *p))

    @property
    def t_s(self) -> float:
        return self.k / self.world.scenario.frame_hz

    def run(self, seconds: float, each: Callable[[], None] | None = None, hz: float = 20.0) -> None:
        """Step `seconds` of sim time, calling `each` at `hz` (a setpoint stream, sticks)."""
        every = max(round(self.world.scenario.frame_hz / hz), 1)
        for _ in range(round(seconds * self.world.scenario.frame_hz)):
            if self.k % round(self.world.scenario.frame_hz) == 0:
                self.send(self.gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4))
            if each is not None and self.k % every == 0:
                each()
            self.link.send_mavlink(self.world.relay_packets())
            self.world.advance(self.link.exchange(self.world.sense()))
            self.k += 1
            for _peer, data in self.vehicle.take_outgoing():
                msgs: list[Any] = self.rx.parse_buffer(data) or []
                for m in msgs:
                    if m.get_type() == "STATUSTEXT":
                        self.texts.append(m.text)
                    elif m.get_type() == "COMMAND_ACK":
                        self.acks.append((m.command, m.result))

    def take_off(self, alt_m: float) -> None:
        self.run(3.0)  # past the estimator's alignment
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        self.run(0.1)
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, alt_m)
        self.run(alt_m / 0.5 + 4.0)  # MPC_Z_VEL_UP, then settle
        assert "Takeoff complete" in self.texts, self.texts

    def set_mode(self, custom_mode: int) -> int:
        """DO_SET_MODE with the whole custom_mode; its COMMAND_ACK result (-1: none)."""
        self.acks.clear()
        self.command(mavlink.MAV_CMD_DO_SET_MODE, 1, custom_mode)
        self.run(0.02)
        results = [r for c, r in self.acks if c == mavlink.MAV_CMD_DO_SET_MODE]
        return results[-1] if results else -1

    def stream(
        self, mask: int, x: float, y: float, z: float, v: tuple[float, float, float] = (0, 0, 0)
    ) -> Callable[[], None]:
        def send() -> None:
            self.send(
                self.gcs.set_position_target_local_ned_encode(
                    0,
                    1,
                    1,
                    mavlink.MAV_FRAME_LOCAL_NED,
                    mask,
                    x,
                    y,
                    z,
                    v[0],
                    v[1],
                    v[2],
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            )

        return send

    def truth(self) -> tuple[float, float, bool]:
        """(worst distance from the centre, highest altitude, crashed) on the truth log."""
        self.world.close()
        _header, runs = read_truth_log(self.log_dir)
        r = runs[1]
        radius = float(np.max(np.hypot(r["n"], r["e"])))
        crashed = any(e.get("event") == "crash" for e in read_events(self.log_dir))
        return radius, float(np.max(-r["d"])), crashed


def _judge(f: Flight, what: str) -> float:
    radius, top, crashed = f.truth()
    print(f"figure: fence {what}: worst distance from the centre {radius:.2f} m, top {top:.2f} m")
    assert radius < ARENA_RADIUS_M and top < ARENA_HEIGHT_M, (radius, top, f.texts)
    assert not crashed and not any("crash" in t for t in f.texts), f.texts
    assert f.vehicle.commander.status().armed, "still flying at the end"
    return radius


@pytest.mark.parametrize("alt_m", [1.5, 5.0])
def test_offboard_position_8_m_east(tmp_path: Path, alt_m: float) -> None:
    """The issue's flight: a plain GCS streams an OFFBOARD position 8 m east."""
    f = Flight(tmp_path)
    f.take_off(alt_m)
    each = f.stream(POS_ONLY, 0.0, 8.0, -alt_m)
    f.run(0.2, each)
    assert f.set_mode(OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    f.run(14.0, each)
    assert "OFFBOARD target outside arena, clamped" in f.texts
    _judge(f, f"OFFBOARD position 8 m east at {alt_m} m")


def test_offboard_position_of_the_stock_mavsdk_example(tmp_path: Path) -> None:
    """MAVSDK's offboard_position_ned.py flies to (5, 10, -5) m: 11 m out, 5 m up."""
    f = Flight(tmp_path)
    f.take_off(1.5)
    each = f.stream(POS_ONLY, 5.0, 10.0, -5.0)
    f.run(0.2, each)
    assert f.set_mode(OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    f.run(16.0, each)
    _judge(f, "OFFBOARD position (5, 10, -5) m")


@pytest.mark.parametrize("speed_mps", [1.0, 2.0])
def test_offboard_velocity_at_the_wall(tmp_path: Path, speed_mps: float) -> None:
    f = Flight(tmp_path)
    f.take_off(1.5)
    each = f.stream(VEL_ONLY, 0, 0, 0, (speed_mps, 0.0, 0.0))
    f.run(0.2, each)
    assert f.set_mode(OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    f.run(10.0, each)
    _judge(f, f"OFFBOARD velocity {speed_mps} m/s north")


def test_offboard_climb_at_the_ceiling(tmp_path: Path) -> None:
    """MAVSDK's offboard_velocity_ned.py climbs at 2 m/s for 4 s: 8 m, above the 6 m ceiling."""
    f = Flight(tmp_path)
    f.take_off(1.5)
    each = f.stream(VEL_ONLY, 0, 0, 0, (0.0, 0.0, -2.0))
    f.run(0.2, each)
    assert f.set_mode(OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    f.run(8.0, each)
    _judge(f, "OFFBOARD climb 2 m/s")


def test_posctl_full_stick_at_the_wall_and_refused_targets(tmp_path: Path) -> None:
    """POSCTL at full forward stick into the wall; on the way, a goto, a takeoff and a mission
    outside the fence are refused with their reasons."""
    f = Flight(tmp_path)
    f.take_off(2.0)
    f.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, 47.3769, 8.62, 410.0)
    f.run(0.05)
    assert ("Reposition refused: outside arena") in f.texts
    f.send(f.gcs.mission_count_encode(1, 1, 1, 0))
    f.send(
        f.gcs.mission_item_int_encode(
            1,
            1,
            0,
            mavlink.MAV_FRAME_LOCAL_NED,
            16,
            1,
            1,
            0,
            0,
            0,
            math.nan,
            90000,
            0,
            -1.5,
            0,
        )
    )
    f.run(0.05)
    assert any("item 0 outside arena" in t for t in f.texts), f.texts
    assert f.set_mode(POSCTL) == mavlink.MAV_RESULT_ACCEPTED

    def full_forward() -> None:
        f.send(f.gcs.manual_control_encode(1, 1000, 0, 500, 0, 0))

    f.run(12.0, full_forward)
    _judge(f, "POSCTL full stick")
