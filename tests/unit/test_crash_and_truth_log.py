from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.hal import ActuatorFrame
from sitl.crash import CrashDetector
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
