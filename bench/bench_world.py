"""World overhead: the SITL world (sensors, mocap, relay, crash detection, truth) against raw
JSBSim stepping of the same models, side by side in one run, for 1, 10 and 50 vehicles.

    .venv/bin/python bench/bench_world.py [--seconds 4] [--repeats 3] [--vehicles 1 10 50]
        [--split]

Prints physics steps per second (all vehicles), the world's real-time factor, and the overhead
ratio (raw / world throughput; the goal is under 1.5x, and 10 vehicles at >= 10x real time).
No autopilots: actuators held at hover trim. Rates are per CPU second of this process
(time.process_time: JSBSim runs in it), so that other work on a shared machine inflates them
less than wall time would; raw and world runs alternate, and each figure is the median of the
repeats. --split adds where a world frame's CPU time goes (relay, sensors, physics, the rest of
advance: mocap capture, crash screens, truth rows), in microseconds per frame, medians.
"""

from __future__ import annotations

import argparse
import statistics
import time

from autopilot.hal import ActuatorFrame
from sitl.airframe import Airframe, hover_trim
from sitl.scenario import Scenario
from sitl.world import World


def _hover_frame(trim: dict[str, float]) -> ActuatorFrame:
    return ActuatorFrame(0, trim["motor_upper"], trim["motor_lower"], 0.0, 0.0, armed=True)


def raw_rate(n: int, sim_s: float, scenario: Scenario) -> float:
    """Physics steps per CPU second of bare Airframe.step on the world's n models: the same
    airframes with the same variations and starts (JSBSim's cost per step depends on the flight:
    ground contact, climbs), taken from a world that is then never used."""
    frames = [v.airframe for v in World(scenario.with_vehicles(n)).vehicles.values()]
    act = _hover_frame(hover_trim("coax"))
    for a in frames:
        a.set_actuators(act)
    steps = int(sim_s * scenario.physics_hz)
    t0 = time.process_time()
    for _ in range(steps):
        for a in frames:
            a.step(1)
    return steps * n / (time.process_time() - t0)


def world_rate(n: int, sim_s: float, scenario: Scenario) -> float:
    """Physics steps per CPU second of the whole world loop (relay, sensors, physics) for n."""
    world = World(scenario.with_vehicles(n))
    act = _hover_frame(hover_trim("coax"))
    acts = dict.fromkeys(world.vehicles, act)
    frames = int(sim_s * scenario.frame_hz)
    t0 = time.process_time()
    for _ in range(frames):
        world.relay_packets()
        world.sense()
        world.advance(acts)
    return frames * scenario.physics_per_frame * n / (time.process_time() - t0)


def world_split(n: int, sim_s: float, scenario: Scenario) -> dict[str, float]:
    """CPU microseconds per HAL frame of each part of the world loop for n vehicles."""
    world = World(scenario.with_vehicles(n))
    act = _hover_frame(hover_trim("coax"))
    acts = dict.fromkeys(world.vehicles, act)
    frames = int(sim_s * scenario.frame_hz)
    physics_s = 0.0
    step = Airframe.step

    def timed_step(self: Airframe, n_steps: int = 1) -> None:
        nonlocal physics_s
        t0 = time.process_time()
        step(self, n_steps)
        physics_s += time.process_time() - t0

    parts = dict.fromkeys(("relay", "sense", "advance"), 0.0)
    Airframe.step = timed_step  # type: ignore[method-assign]
    try:
        for _ in range(frames):
            for name, call in (
                ("relay", world.relay_packets),
                ("sense", world.sense),
                ("advance", lambda: world.advance(acts)),
            ):
                t0 = time.process_time()
                call()
                parts[name] += time.process_time() - t0
    finally:
        Airframe.step = step  # type: ignore[method-assign]
    parts["advance"] -= physics_s
    return {
        "relay": parts["relay"] / frames * 1e6,
        "sensors": parts["sense"] / frames * 1e6,
        "physics": physics_s / frames * 1e6,
        "advance rest": parts["advance"] / frames * 1e6,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=4.0, help="sim seconds per measurement")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--vehicles", type=int, nargs="+", default=[1, 10, 50])
    parser.add_argument("--split", action="store_true", help="CPU us per frame of each part")
    args = parser.parse_args()
    scenario = Scenario()
    print(
        f"physics {scenario.physics_hz:g} Hz, HAL frames {scenario.frame_hz:g} Hz; "
        f"medians of {args.repeats}, per CPU second"
    )
    print(
        f"{'vehicles':>8} {'raw steps/s':>12} {'world steps/s':>14} {'world RT x':>11} "
        f"{'overhead':>9}"
    )
    for n in args.vehicles:
        sim_s = args.seconds / max(1, n // 5)
        raws, worlds = [], []
        for _ in range(args.repeats):
            raws.append(raw_rate(n, sim_s, scenario))
            worlds.append(world_rate(n, sim_s, scenario))
        raw, world = statistics.median(raws), statistics.median(worlds)
        rt = world / (scenario.physics_hz * n)
        print(f"{n:>8} {raw:>12.0f} {world:>14.0f} {rt:>10.1f}x {raw / world:>8.2f}x")
    if args.split:
        print("CPU us per HAL frame, medians (physics: JSBSim steps inside advance)")
        print(f"{'vehicles':>8} {'relay':>8} {'sensors':>8} {'physics':>8} {'advance rest':>13}")
        for n in args.vehicles:
            sim_s = args.seconds / max(1, n // 5)
            runs = [world_split(n, sim_s, scenario) for _ in range(args.repeats)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            print(
                f"{n:>8} {med['relay']:>8.0f} {med['sensors']:>8.0f} {med['physics']:>8.0f} "
                f"{med['advance rest']:>13.0f}"
            )


if __name__ == "__main__":
    main()
