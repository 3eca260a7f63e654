"""Estimator speed and accuracy side by side: filterpy's stock UKF, our vectorised UKF, our
square-root UKF and the EKF baseline on the same model and the same recorded SITL data.

    .venv/bin/python bench/bench_estimators.py [--runs 6] [--seconds 12] [--repeats 3]
        [--consistency]

Speed: every form replays the same recorded flight (mocap, sonar and magnetometer as they came);
the time of each predict and each mocap update is taken with time.process_time_ns around the
call (CPU time of this process, so that other work on a shared machine inflates it less than wall
time would), and the median over the run is printed with its ratio to filterpy's, like `12.3x`.
The maximum sustainable rate is 1 / (predict + one mocap update): the highest IMU rate at which
one core could predict and fuse a mocap sample every step.

Accuracy: RMS errors after take-off over `--runs` seeded flights, for both IMU presets, with and
without mocap (sitl.estimator_eval), each preset with its own tuning.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from autopilot.estimation import NavigationFilter
from sitl.estimator_eval.metrics import EVAL_SPACING_S, accuracy, consistency
from sitl.estimator_eval.recording import FlightRecord, record_flights
from sitl.estimator_eval.replay import make_registry, replay
from sitl.estimator_eval.tuning import tuning_for

FORMS = (("filterpy UKF (stock)", "ukf", True), ("vectorised UKF", "ukf", False),
         ("square-root UKF", "srukf", False), ("EKF", "ekf", False))  # fmt: skip
FROM_S = 3.0
PROCESS_NOISE = ("EKF_GYR_NOISE", "EKF_ACC_NOISE", "EKF_GYR_B_NOISE", "EKF_ACC_B_NOISE")


def time_form(record: FlightRecord, form: str, reference: bool) -> tuple[float, float]:
    """Median CPU µs per predict and per mocap update of one form over run 0 of record."""
    nf = NavigationFilter(make_registry(tuning_for(record.preset)), reference=reference, form=form)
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
    rows = []
    for label, form, reference in FORMS:
        best = min((time_form(record, form, reference) for _ in range(repeats)), key=sum)
        rows.append((label, *best))
    base_step = rows[0][1] + rows[0][2]
    print(f"speed ({record.preset}, {record.n_frames} IMU steps, median CPU µs, best of {repeats})")
    for label, pred, upd in rows:
        step = pred + upd
        print(f"  {label:22s} predict {pred:7.1f} µs  mocap update {upd:7.1f} µs  step {step:7.1f}"
              f" µs  {base_step / step:5.1f}x  max rate {1e6 / step:6.0f} Hz")  # fmt: skip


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
    args = parser.parse_args()
    speed_table(record_flights(1, args.seconds, "mpu6000", seed=20), args.repeats)
    accuracy_table(args.runs, args.seconds)
    if args.consistency:
        consistency_table(30, 7.0)


if __name__ == "__main__":
    main()
