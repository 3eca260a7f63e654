"""JSBSim stepping speed of one airframe: bare FGFDMExec.run, Airframe.step, and Airframe.step
with truth() read every 4 steps (a 100 Hz sensor frame at 400 Hz physics), side by side.

    .venv/bin/python bench/bench_jsbsim.py [--model coax] [--seconds 10] [--repeats 5]

Prints the median physics steps per wall second of each, the real-time factor at the model's
physics rate, and the ratios against bare JSBSim. A benchmark, not a test: nothing is asserted.
The helicopter hovers at its trim the whole time (the rotor forces are all being computed).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

from autopilot.hal import ActuatorFrame
from sitl.airframe import Airframe, hover_trim


def _hovering(model: str, trim: dict) -> Airframe:
    act = ActuatorFrame(
        0, trim["motor_upper"], trim["motor_lower"], trim["servo_roll"], trim["servo_pitch"], True
    )
    return Airframe(
        model,
        pos_ned_m=(0.0, 0.0, -2.0),
        roll_rad=trim["roll_rad"],
        pitch_rad=trim["pitch_rad"],
        initial_actuators=act,
    )


def _rate(run: Callable[[int], None], steps: int) -> float:
    t0 = time.perf_counter()
    run(steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="coax")
    parser.add_argument("--seconds", type=float, default=10.0, help="sim seconds per run")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    trim = hover_trim(args.model)
    results: dict[str, list[float]] = {"bare JSBSim run()": [], "Airframe.step": [], "+truth/4": []}
    physics_hz = 0.0
    for _ in range(args.repeats):
        af = _hovering(args.model, trim)
        physics_hz = 1.0 / af.physics_dt_s
        steps = round(args.seconds * physics_hz)
        fdm_run = af._fdm.run  # the bare JSBSim step, for the baseline only

        def bare(n: int, fdm_run=fdm_run) -> None:
            for _ in range(n):
                fdm_run()

        results["bare JSBSim run()"].append(_rate(bare, steps))
        af = _hovering(args.model, trim)
        results["Airframe.step"].append(_rate(af.step, steps))
        af = _hovering(args.model, trim)

        def with_truth(n: int, af=af) -> None:
            for _ in range(n // 4):
                af.step(4)
                af.truth()

        results["+truth/4"].append(_rate(with_truth, steps))

    base = statistics.median(results["bare JSBSim run()"])
    print(f"model {args.model}, physics {physics_hz:g} Hz, {args.seconds:g} sim s x {args.repeats}")
    print(f"{'':20s} {'steps/s':>10s} {'x real time':>12s} {'vs bare':>8s}")
    for name, rates in results.items():
        med = statistics.median(rates)
        print(f"{name:20s} {med:10.0f} {med / physics_hz:12.0f} {med / base:8.2f}")


if __name__ == "__main__":
    main()
