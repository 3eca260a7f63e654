"""MAVSDK's stock examples, step by step, against our vehicle in SITL at real time.

Each test follows the call sequence of one example shipped with MAVSDK-Python
(examples/takeoff_and_land.py, offboard_velocity_ned.py, offboard_position_ned.py, goto.py):
the same calls in the same order with the same values and pauses, written here for the v4
native binding (`Mavsdk` + `first_autopilot` instead of `System().connect`, plugins built from
the System). Every example first waits for `health.is_global_position_ok and
health.is_home_position_ok`, which the vehicle reports from mocap through its geodetic origin.

Each must run to its end and leave the helicopter inside the arena: flown, or refused with a
reason (the examples fly 8 m up and 10 m out of a 12 m arena 6 m high), never crashed. Judged on
the truth log.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from pathlib import Path

import numpy as np
import pytest
from mavsdk.asyncio import MavsdkError
from mavsdk.asyncio.plugins.offboard import PositionNedYaw, VelocityNedYaw

from sitl.scenario import ARENA_HEIGHT_M, ARENA_RADIUS_M
from sitl.truth_log import read_events, read_truth_log
from tests.interop.mavsdk_session import MavsdkSession, first_where, mavsdk_session
from tests.sitl_harness import running_sitl

pytestmark = pytest.mark.interop

HEALTH_WALL_S = 30.0


async def _wait_for_global_position(s: MavsdkSession) -> None:
    # "Waiting for drone to have a global position estimate..."
    await first_where(
        s.telemetry.subscribe_health(),
        lambda h: h.is_global_position_ok and h.is_home_position_ok,
        HEALTH_WALL_S,
        "health: global position and home ok",
    )


async def _takeoff_and_land(s: MavsdkSession, log: list[str]) -> None:
    await _wait_for_global_position(s)
    log.append("-- Arming")
    await s.action.arm()
    log.append("-- Taking off")
    await s.action.takeoff()
    await asyncio.sleep(10)
    log.append("-- Landing")
    await s.action.land()


async def _offboard_example(s: MavsdkSession, log: list[str], position: bool, steps) -> None:
    """The two offboard examples share their frame: arm, one setpoint, start, the steps (text,
    setpoint, pause s), stop."""
    set_sp = s.offboard.set_position_ned if position else s.offboard.set_velocity_ned
    await _wait_for_global_position(s)
    log.append("-- Arming")
    await s.action.arm()
    log.append("-- Setting initial setpoint")
    await set_sp(PositionNedYaw(0.0, 0.0, 0.0, 0.0) if position else VelocityNedYaw(0, 0, 0, 0))
    log.append("-- Starting offboard")
    await s.offboard.start()
    for text, sp, pause_s in steps:
        log.append(text)
        await set_sp(sp)
        await asyncio.sleep(pause_s)
    log.append("-- Stopping offboard")
    await s.offboard.stop()


async def _offboard_velocity_ned(s: MavsdkSession, log: list[str]) -> None:
    steps = (
        ("-- Go up 2 m/s", VelocityNedYaw(0.0, 0.0, -2.0, 0.0), 4),
        ("-- Go North 2 m/s, turn to face East", VelocityNedYaw(2.0, 0.0, 0.0, 90.0), 4),
        ("-- Go South 2 m/s, turn to face West", VelocityNedYaw(-2.0, 0.0, 0.0, 270.0), 4),
        ("-- Go West 2 m/s, turn to face East", VelocityNedYaw(0.0, -2.0, 0.0, 90.0), 4),
        ("-- Go East 2 m/s", VelocityNedYaw(0.0, 2.0, 0.0, 0.0), 4),
        ("-- Turn to face South", VelocityNedYaw(0.0, 0.0, 0.0, 180.0), 2),
        ("-- Go down 1 m/s, turn to face North", VelocityNedYaw(0.0, 0.0, 1.0, 0.0), 4),
    )
    await _offboard_example(s, log, False, steps)


async def _offboard_position_ned(s: MavsdkSession, log: list[str]) -> None:
    steps = (
        ("-- Go 0m North, 0m East, -5m Down", PositionNedYaw(0.0, 0.0, -5.0, 0.0), 10),
        ("-- Go 5m North, 0m East, -5m Down", PositionNedYaw(5.0, 0.0, -5.0, 90.0), 10),
        ("-- Go 5m North, 10m East, -5m Down", PositionNedYaw(5.0, 10.0, -5.0, 90.0), 15),
        ("-- Go 0m North, 10m East, 0m Down", PositionNedYaw(0.0, 10.0, 0.0, 180.0), 10),
    )
    await _offboard_example(s, log, True, steps)


async def _goto(s: MavsdkSession, log: list[str]) -> None:
    await _wait_for_global_position(s)
    log.append("Fetching amsl altitude at home location....")
    home = await first_where(s.telemetry.subscribe_home(), lambda _h: True, 10.0, "home")
    absolute_altitude = home.absolute_altitude_m
    log.append("-- Arming")
    await s.action.arm()
    log.append("-- Taking off")
    await s.action.takeoff()
    await asyncio.sleep(1)
    # The example flies 20 m above home to a point on the Zurich lake shore.
    flying_alt = absolute_altitude + 20.0
    log.append("-- Going to Zurich lake")
    await s.action.goto_location(47.397606, 8.543060, flying_alt, 0)


def _fly_example(
    tmp_path: Path, example: Callable[[MavsdkSession, list[str]], Awaitable[None]]
) -> tuple[list[str], str]:
    """Run one example; (the example's printed progress, its error: '' when it ran to the end).
    The helicopter then gets a few seconds to do what it was last told."""
    log: list[str] = []

    async def run() -> str:
        with running_sitl(tmp_path, vehicles=1, speed="1") as sitl:
            async with mavsdk_session(sitl.mavsdk_port) as s:
                try:
                    await example(s, log)
                    error = ""
                except MavsdkError as exc:
                    error = str(exc)  # refused, with the vehicle's reason in its STATUSTEXT
                await asyncio.sleep(5)
        return error

    return log, asyncio.run(run())


def _inside_and_whole(log_dir: Path) -> tuple[float, float]:
    _header, runs = read_truth_log(log_dir)
    r = runs[1]
    radius, top = float(np.max(np.hypot(r["n"], r["e"]))), float(np.max(-r["d"]))
    crashes = [e for e in read_events(log_dir) if e.get("event") == "crash"]
    assert radius < ARENA_RADIUS_M and top < ARENA_HEIGHT_M, (radius, top)
    assert not crashes, crashes
    return radius, top


def test_takeoff_and_land_example_runs_to_the_end(tmp_path: Path) -> None:
    log, error = _fly_example(tmp_path, _takeoff_and_land)
    assert error == "" and log[-1] == "-- Landing", (error, log)
    radius, top = _inside_and_whole(tmp_path / "sitl")
    print(f"figure: takeoff_and_land ran to the end; worst r {radius:.2f} m, top {top:.2f} m")


def test_offboard_velocity_ned_example_runs_to_the_end_inside(tmp_path: Path) -> None:
    log, error = _fly_example(tmp_path, _offboard_velocity_ned)
    assert error == "" and log[-1] == "-- Stopping offboard", (error, log)
    radius, top = _inside_and_whole(tmp_path / "sitl")
    print(f"figure: offboard_velocity_ned ran to the end; worst r {radius:.2f} m, top {top:.2f} m")


def test_offboard_position_ned_example_runs_to_the_end_inside(tmp_path: Path) -> None:
    log, error = _fly_example(tmp_path, _offboard_position_ned)
    assert error == "" and log[-1] == "-- Stopping offboard", (error, log)
    radius, top = _inside_and_whole(tmp_path / "sitl")
    print(f"figure: offboard_position_ned ran to the end; worst r {radius:.2f} m, top {top:.2f} m")


def test_goto_example_is_refused_with_a_reason_and_stays_inside(tmp_path: Path) -> None:
    """The example's Zurich lake point is 2 km from our arena: refused, the helicopter holds."""
    log, error = _fly_example(tmp_path, _goto)
    assert log[-1] == "-- Going to Zurich lake" and "DENIED" in error, (error, log)
    radius, top = _inside_and_whole(tmp_path / "sitl")
    print(f"figure: goto ran to its goto, refused ({error}); worst r {radius:.2f} m, top {top:.2f}")
