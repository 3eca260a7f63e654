"""MAVSDK v4 (the native ctypes binding, package `mavsdk` 4.1.0) as a ground station, for tests.

API facts used here (read from .venv/lib/python3.11/site-packages/mavsdk/, see docs/interop.md):
`mavsdk.asyncio.Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))`,
`add_any_connection("udpin://0.0.0.0:<port>")`, `first_autopilot(timeout_s)` -> System or None; the
plugins are built from the System: `ActionAsync(system)`, `TelemetryAsync(system)`, ... Their
blocking calls run in the default executor; subscriptions are async generators fed from MAVSDK's
callback thread.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, System
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

T = TypeVar("T")

# SITL startup (JSBSim model load, autopilot processes, estimator alignment) before the first
# heartbeat, in wall seconds at speed 1.
DISCOVERY_TIMEOUT_WALL_S = 30.0


@dataclass
class MavsdkSession:
    mavsdk: Mavsdk
    system: System
    action: ActionAsync
    telemetry: TelemetryAsync
    offboard: OffboardAsync
    mission: MissionAsync
    param: ParamAsync


@asynccontextmanager
async def mavsdk_session(port: int) -> AsyncIterator[MavsdkSession]:
    """A MAVSDK ground station on udpin://0.0.0.0:<port> with the first autopilot it discovers."""
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://0.0.0.0:{port}")
        system = await mavsdk.first_autopilot(timeout_s=DISCOVERY_TIMEOUT_WALL_S)
        if system is None:
            raise AssertionError(
                f"MAVSDK discovered no autopilot on UDP {port} in {DISCOVERY_TIMEOUT_WALL_S:g} s"
            )
        session = MavsdkSession(
            mavsdk,
            system,
            ActionAsync(system),
            TelemetryAsync(system),
            OffboardAsync(system),
            MissionAsync(system),
            ParamAsync(system),
        )
        try:
            yield session
        finally:
            # Plugins hold handles into the System; release them before Mavsdk is destroyed.
            for plugin in (
                session.action,
                session.telemetry,
                session.offboard,
                session.mission,
                session.param,
            ):
                plugin.destroy()


async def first_where(
    stream: AsyncIterator[T],
    predicate: Callable[[T], bool],
    timeout_wall_s: float,
    what: str,
    context: Callable[[], str] | None = None,
) -> T:
    """The first item of a MAVSDK subscription that satisfies `predicate`; AssertionError naming
    `what`, the last item seen and `context()` (e.g. the vehicle's reported state) when none does
    within `timeout_wall_s`."""
    last: list[Any] = []

    async def scan() -> T:
        async for item in stream:
            last[:] = [item]
            if predicate(item):
                return item
        raise AssertionError(f"MAVSDK stream for {what} ended")

    try:
        return await asyncio.wait_for(scan(), timeout_wall_s)
    except TimeoutError:
        seen = last[0] if last else "nothing"
        extra = f"; {context()}" if context is not None else ""
        raise AssertionError(
            f"MAVSDK: no {what} within {timeout_wall_s:g} s; last seen: {seen}{extra}"
        ) from None
