from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.hal import ActuatorFrame
from sitl.crash import CrashDetector
from sitl.scenario import ARENA_HEIGHT_M
from sitl.truth import TruthState
from sitl.truth_log import COLUMNS, TruthLogWriter, read_events, read_truth_log

pytestmark = pytest.mark.unit

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


def truth(
    t_us: int = 0, pos=(0.0, 0.0, -1.0), vel=(0.0, 0.0, 0.0), q=LEVEL, on_ground: bool = False
) -> TruthState:
    return TruthState(
        t_us,
        np.array(pos),
        np.array(vel),
        np.asarray(q),
        np.zeros(3),
        np.array([0.0, 0.0, -9.81]),
        (200.0, 210.0),
        on_ground,
        30.0,
    )


def test_quiet_flight_is_no_crash() -> None:
    assert CrashDetector().check({1: truth(), 2: truth(pos=(0.0, 1.0, -1.0))}) == []


def test_each_kind_of_crash() -> None:
    tilted = np.array([math.cos(math.radians(45)), math.sin(math.radians(45)), 0.0, 0.0])  # 90 deg
    events = CrashDetector().check(
        {
            1: truth(pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 2.5), on_ground=True),
            2: truth(q=tilted, pos=(2.0, 0.0, -1.0)),
            3: truth(pos=(6.2, 0.0, -1.0)),
            4: truth(pos=(-2.0, 0.0, -1.0)),
            5: truth(pos=(-2.0, 0.2, -1.0)),
        }
    )
    kinds = {(e.sysid, e.kind) for e in events}
    assert kinds == {
        (1, "ground-impact"),
        (2, "tilt"),
        (3, "left-arena"),
        (4, "collision"),
        (5, "collision"),
    }


def test_a_crash_is_reported_once() -> None:
    detector = CrashDetector()
    far = truth(pos=(7.0, 0.0, -1.0))
    assert len(detector.check({1: far})) == 1
    assert detector.check({1: far}) == []


def test_truth_log_round_trip_and_truncated_tail(tmp_path: Path) -> None:
    log = TruthLogWriter(tmp_path, {"physics_hz": 400.0})
    for k in range(250):
        log.record(1, truth(t_us=k * 10_000, pos=(0.0, 0.0, -k * 0.01)), ActuatorFrame(0, 0.7))
        log.record(2, truth(t_us=k * 10_000), ActuatorFrame(0, armed=True))
    log.event({"t_us": 5, "event": "crash", "sysid": 2})
    log.close()
    header, runs = read_truth_log(tmp_path)
    assert header["columns"] == list(COLUMNS) and header["physics_hz"] == 400.0
    assert set(runs) == {1, 2}
    assert runs[1]["d"][-1] == pytest.approx(-2.49)
    assert runs[1]["motor_upper"][0] == pytest.approx(0.7)
    assert np.all(runs[2]["armed"] == 1.0)
    assert read_events(tmp_path) == [{"t_us": 5, "event": "crash", "sysid": 2}]
    # A run killed mid-record keeps every whole record.
    path = tmp_path / "truth.bin"
    path.write_bytes(path.read_bytes()[:-17])
    _, cut = read_truth_log(path)
    assert len(cut[1]["t_us"]) + len(cut[2]["t_us"]) == 499


def _row(s: TruthState) -> np.ndarray:
    return np.concatenate(
        [s.pos_ned_m, s.vel_ned_mps, s.q_ned_frd, s.omega_frd_radps, s.accel_frd_mps2,
         s.rotor_speed_radps, [s.power_w, float(s.on_ground)]]
    )  # fmt: skip


def test_row_check_gives_the_same_events_as_the_truth_check() -> None:
    """Random flocks near every limit (and some beyond): check_rows and check agree event for
    event, frame after frame, with crashed vehicles left out from then on."""
    rng = np.random.default_rng(3)
    by_truth, by_rows = CrashDetector(), CrashDetector()
    found: set[str] = set()
    for k in range(300):
        truths = {}
        for sysid in (3, 1, 7, 4, 9, 2):
            tilt = rng.uniform(0.0, math.radians(85.0)) if rng.random() < 0.05 else 0.1
            axis = rng.uniform(0.0, 2.0 * math.pi)
            q = np.array([math.cos(tilt / 2), math.sin(tilt / 2) * math.cos(axis),
                          math.sin(tilt / 2) * math.sin(axis), 0.0])  # fmt: skip
            r = rng.uniform(5.8, 6.2) if rng.random() < 0.03 else rng.uniform(0.0, 1.0)
            a = rng.uniform(0.0, 2.0 * math.pi)
            up = rng.uniform(ARENA_HEIGHT_M - 0.2, ARENA_HEIGHT_M + 0.2)
            pos = (r * math.cos(a), r * math.sin(a), -(up if rng.random() < 0.03 else 1.0))
            vel = (0.0, 0.0, rng.uniform(0.0, 2.0))
            truths[sysid] = truth(k * 10_000, pos, vel, q, on_ground=bool(rng.random() < 0.1))
        if k % 5 == 0:  # revive the flock now and then, so that every kind keeps occurring
            by_truth, by_rows = CrashDetector(), CrashDetector()
        want = by_truth.check(truths)
        ids = list(truths)
        got = by_rows.check_rows(k * 10_000, ids, np.array([_row(truths[i]) for i in ids]))
        assert got == want, k
        found.update(e.kind for e in want)
    assert found == {"ground-impact", "tilt", "left-arena", "collision"}


def test_flock_record_writes_what_per_vehicle_records_write(tmp_path: Path) -> None:
    acts = [ActuatorFrame(0, 0.5, 0.6, -0.1, 0.2, armed=True), ActuatorFrame(0)]
    one = TruthLogWriter(tmp_path / "one", {"scenario": "x"})
    flock = TruthLogWriter(tmp_path / "flock", {"scenario": "x"})
    for k in range(3):
        states = {5: truth(k * 10_000, vel=(0.1, 0.2, 0.3)), 2: truth(k * 10_000, on_ground=True)}
        for (sysid, s), act in zip(states.items(), acts, strict=True):
            one.record(sysid, s, act)
        rows = np.array([_row(s) for s in states.values()])
        flock.record_rows(k * 10_000, list(states), rows, acts)
    one.close()
    flock.close()
    assert (tmp_path / "one" / "truth.bin").read_bytes() == (
        tmp_path / "flock" / "truth.bin"
    ).read_bytes()
