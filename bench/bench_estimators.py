"""Estimator speed and accuracy side by side: filterpy's stock UKF, our UKF, square-root UKF
and EKF in their numpy and their compiled (numba) forms, on the same model and the same recorded
SITL data.

    .venv/bin/python bench/bench_estimators.py [--runs 6] [--seconds 12] [--repeats 3]
        [--consistency] [--startup] [--speed-only]

Speed: every form replays the same recorded flight (mocap, sonar and magnetometer as they came);
the time of each predict and each mocap update is taken with time.process_time_ns around the
call (CPU time of this process, so that other work on a shared machine inflates it less than wall
time would). Per form the median over the flight, then the median of --repeats replays (the
forms take turns, so a busy spell of the machine falls on all of them), printed with the ratio to
filterpy's, like `12.3x`, beside the goal (issue 12: the flying UKF and square-root UKF step
<= 50 µs and >= 100x filterpy). The maximum sustainable rate is 1 / (predict + one mocap update):
the highest IMU rate at which one core could predict and fuse a mocap sample every step.

Startup (--startup): wall time of a fresh process to import the estimator, build a filter and
take its first predict + mocap update, with the compiled kernels' cache cold (an empty
NUMBA_CACHE_DIR: what the first start after an edit, or `make setup`, pays), warm (the same
directory again), and with numba hidden (the numpy fallback); medians of --repeats.

Accuracy: RMS errors after take-off over `--runs` seeded flights, for both IMU presets, with and
without mocap (sitl.estimator_eval), each preset with its own tuning.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from autopilot.estimation import NavigationFilter
from autopilot.estimation.compiled import compiler_status
from sitl.estimator_eval.metrics import EVAL_SPACING_S, accuracy, consistency
from sitl.estimator_eval.recording import FlightRecord, record_flights
from sitl.estimator_eval.replay import make_registry, replay
from sitl.estimator_eval.tuning import tuning_for

# label, form, compiled, reference
FORMS = (("filterpy UKF (stock)", "ukf", False, True),
         ("UKF numpy", "ukf", False, False), ("square-root UKF numpy", "srukf", False, False),
         ("EKF numpy", "ekf", False, False),
         ("UKF compiled", "ukf", True, False), ("square-root UKF compiled", "srukf", True, False),
         ("EKF compiled", "ekf", True, False))  # fmt: skip
GOAL_STEP_US = 50.0
GOAL_RATIO = 100.0
FROM_S = 3.0
PROCESS_NOISE = ("EKF_GYR_NOISE", "EKF_ACC_NOISE", "EKF_GYR_B_NOISE", "EKF_ACC_B_NOISE")


def time_form(
    record: FlightRecord, form: str, compiled: bool, reference: bool
) -> tuple[float, float]:
    """Median CPU µs per predict and per mocap update of one form over run 0 of record."""
    nf = NavigationFilter(
        make_registry(tuning_for(record.preset)), form=form, compiled=compiled, reference=reference
    )
    clock = time.process_time_ns
    predict_ns, update_ns = [], []
    track, m = record.mocap[0], 0
    for k in range(record.n_frames):
        t_us = int(record.t_us[k])
        t0 = clock()
        nf.predict(t_us, record.gyro_frd_radps[0, k], record.accel_frd_mps2[0, k])
        if nf.aligned:
            predict_ns.append(clock() - t0)
        while m < track.capture_t_us.size and track.delivered_frame[m] <= k:
            t0 = clock()
            fused = nf.update_mocap(int(track.capture_t_us[m]), track.pos_ned_m[m],
                                    track.q_ned_frd[m])  # fmt: skip
            if fused:
                update_ns.append(clock() - t0)
            m += 1
        sonar = record.sonar_range_m[0, k]
        if np.isfinite(sonar):
            nf.update_sonar(t_us, float(sonar))
    return statistics.median(predict_ns) / 1e3, statistics.median(update_ns) / 1e3


def speed_table(record: FlightRecord, repeats: int) -> None:
    status = compiler_status()
    forms = [f for f in FORMS if status.available or not f[2]]
    timings: dict[str, list[tuple[float, float]]] = {f[0]: [] for f in forms}
    for k in range(repeats):
        _progress(f"speed: replay {k + 1}/{repeats} of {len(forms)} forms")
        for label, form, compiled, reference in forms:
            timings[label].append(time_form(record, form, compiled, reference))
    rows = [
        (label, statistics.median(p for p, _ in runs), statistics.median(u for _, u in runs))
        for label, runs in timings.items()
    ]
    base_step = rows[0][1] + rows[0][2]
    compiler = status.detail if status.available else f"compiled forms not run: {status.detail}"
    print(f"speed ({record.preset}, {record.n_frames} IMU steps, CPU µs: median over the flight,"
          f" median of {repeats} replays; {compiler})")  # fmt: skip
    for label, pred, upd in rows:
        step = pred + upd
        print(f"  {label:25s} predict {pred:7.1f} µs  mocap update {upd:7.1f} µs  step {step:7.1f}"
              f" µs  {base_step / step:6.1f}x  max rate {1e6 / step:6.0f} Hz")  # fmt: skip
    print(
        f"  goal: the flying UKF and square-root UKF step <= {GOAL_STEP_US:.0f} µs and >= "
        f"{GOAL_RATIO:.0f}x filterpy ({base_step / GOAL_RATIO:.1f} µs here)"
    )
    for label, pred, upd in rows:
        if label in ("UKF compiled", "square-root UKF compiled"):
            step = pred + upd
            met = step <= GOAL_STEP_US and base_step / step >= GOAL_RATIO
            print(f"    {label:25s} {step:6.1f} µs, {base_step / step:6.1f}x: "
                  f"{'met' if met else 'NOT met'}")  # fmt: skip


# One fresh process: import the estimator, build a filter, take its first predict + mocap update
# (the first two IMU samples only store and align nothing; the timed step is an aligned one).
_FIRST_STEP = """
import sys, time
t0 = time.perf_counter()
if sys.argv[1] == "hidden":
    sys.modules["numba"] = None
import numpy as np
from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter
from autopilot.params import ParamRegistry
nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS))
t_import = time.perf_counter()
g, a, q = np.zeros(3), np.array([0.0, 0.0, -9.80665]), np.array([1.0, 0.0, 0.0, 0.0])
k = 0
while not nf.aligned:
    k += 1
    nf.predict(k * 10_000, g, a)
    nf.update_mocap(k * 10_000, np.zeros(3), q)
t1 = time.perf_counter()
nf.predict((k + 1) * 10_000, g, a)
nf.update_mocap((k + 1) * 10_000, np.zeros(3), q)
t_step = time.perf_counter() - t1
print(t_import - t0, t_step, nf.implementation)
"""


def startup_table(repeats: int) -> None:
    """Cold / warm / numpy-fallback start of a fresh process (module docstring)."""
    rows: dict[str, list[tuple[float, float, str]]] = {"cold": [], "warm": [], "numpy": []}
    for k in range(repeats):
        _progress(f"startup: round {k + 1}/{repeats} (cold, warm, numpy)")
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache}
            for case in ("cold", "warm"):
                rows[case].append(_first_step(env, "shown"))
        rows["numpy"].append(_first_step(dict(os.environ), "hidden"))
    print(f"\nstartup (a fresh process; wall s, median of {repeats})")
    for case, runs in rows.items():
        imp = statistics.median(r[0] for r in runs)
        step_ms = statistics.median(r[1] for r in runs) * 1e3
        print(f"  {case:5s} import + filter {imp:6.2f} s   first aligned step {step_ms:6.2f} ms"
              f"   ({runs[0][2]})")  # fmt: skip


def _progress(text: str) -> None:
    print(f"  ... {text}", file=sys.stderr, flush=True)


def _first_step(env: dict[str, str], numba: str) -> tuple[float, float, str]:
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_STEP, numba],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split(maxsplit=2)
    return float(out[0]), float(out[1]), out[2].strip()


def accuracy_table(runs: int, seconds: float) -> None:
    print(f"\naccuracy (RMS after {FROM_S:.0f} s, {runs} seeded SITL flights each)")
    print(f"  {'preset':9s} {'mocap':5s} {'form':6s} {'att deg':>8s} {'pos m':>8s} {'vel m/s':>8s}"
          f" {'gb deg/s':>9s} {'ab m/s2':>8s} {'gb conv s':>9s} {'ab conv s':>9s}")  # fmt: skip
    for preset in ("mpu6000", "memsense"):
        record = record_flights(runs, seconds, preset, seed=21)
        for with_mocap in (True, False):
            for form in ("ukf", "srukf", "ekf"):
                fr = [replay(record, i, form=form, params=tuning_for(preset),
                             with_mocap=with_mocap) for i in range(runs)]  # fmt: skip
                a = accuracy(record, fr, FROM_S)
                print(f"  {preset:9s} {'yes' if with_mocap else 'no':5s} {form:6s}"
                      f" {a.att_deg:8.3f} {a.pos_m:8.4f} {a.vel_mps:8.4f} {a.gyro_bias_degps:9.4f}"
                      f" {a.accel_bias_mps2:8.4f} {a.gyro_bias_converge_s:9.2f}"
                      f" {a.accel_bias_converge_s:9.2f}", flush=True)  # fmt: skip


def consistency_table(runs: int, seconds: float) -> None:
    """ANEES / mocap ANIS against their chi-square intervals over `runs` seeded flights, for
    each preset's tuning and its negative control (process noise x0.1)."""
    print(
        f"\nconsistency ({runs} seeded SITL flights, from {FROM_S:.0f} s, every "
        f"{EVAL_SPACING_S} s; share of instants inside the 95 % interval, pass >= 80 %)"
    )
    for preset in ("mpu6000", "memsense"):
        record = record_flights(runs, seconds, preset, seed=11)
        tuning = tuning_for(preset)
        low_q = {**tuning, **{n: tuning[n] * math.sqrt(0.1) for n in PROCESS_NOISE}}
        for label, params in (("tuned", tuning), ("Q x0.1", low_q)):
            fr = [replay(record, i, params=params) for i in range(runs)]
            c = consistency(record, fr, FROM_S)
            lo, hi = c.nees_bounds
            verdict = "consistent" if c.consistent else "NOT consistent"
            print(
                f"  {preset:9s} {label:7s} ANEES {np.median(c.anees):6.1f} (interval {lo:.1f}"
                f"-{hi:.1f}) inside {c.nees_inside:4.0%}   mocap ANIS"
                f" {np.nanmedian(c.anis):5.2f} inside {c.nis_inside:4.0%}   {verdict}",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--consistency", action="store_true", help="also the 30-run NEES/NIS table (minutes)"
    )
    parser.add_argument(
        "--startup", action="store_true", help="also cold / warm / numpy process start (minutes)"
    )
    parser.add_argument("--speed-only", action="store_true", help="the speed table only")
    args = parser.parse_args()
    speed_table(record_flights(1, args.seconds, "mpu6000", seed=20), args.repeats)
    if args.startup:
        startup_table(args.repeats)
    if args.speed_only:
        return
    accuracy_table(args.runs, args.seconds)
    if args.consistency:
        consistency_table(30, 7.0)


if __name__ == "__main__":
    main()
