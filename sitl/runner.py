"""Run a world in lockstep: the loop shared by `ultraswarm sitl`, regression runs and tests."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from sitl.crash import CrashEvent
from sitl.lockstep import Lockstep
from sitl.wallclock import Pacer, monotonic_s
from sitl.world import World


@dataclass
class RunResult:
    frames: int = 0
    sim_s: float = 0.0
    wall_s: float = 0.0  # from the first frame answered to the last
    crashes: list[CrashEvent] = field(default_factory=list)


def run_lockstep(
    world: World,
    link: Lockstep,
    *,
    until_t_us: int | None = None,
    speed: float | None = None,
    should_stop: Callable[[World], bool] = lambda _w: False,
    on_frame: Callable[[World], None] | None = None,
) -> RunResult:
    """Step until sim time reaches until_t_us (forever when None) or should_stop says so.

    speed: sim seconds per wall second (1.0 real time), None as fast as possible.
    """
    pacer = Pacer(speed)
    result = RunResult()
    t0 = world.t_us
    wall0 = None
    while (until_t_us is None or world.t_us < until_t_us) and not should_stop(world):
        link.send_mavlink(world.relay_packets())
        actuators = link.exchange(world.sense())
        result.crashes += world.advance(actuators)
        result.frames += 1
        if wall0 is None:
            wall0 = monotonic_s()  # the first frame waits for every autopilot to start
        if on_frame is not None:
            on_frame(world)
        pacer.wait(world.t_us)
    result.sim_s = (world.t_us - t0) / 1e6
    result.wall_s = 0.0 if wall0 is None else monotonic_s() - wall0
    return result
