"""Regression criteria on synthetic flights: each passes what it should and fails what it should."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ultraswarm.criteria import Flown, judge
from ultraswarm.pilot import FlightRecord, Window

pytestmark = pytest.mark.unit

T_S = np.arange(0.0, 20.0, 0.01)


def _run(n=None, e=None, d=None, vn=None, armed=None, motor=None, on_ground=None):
    z = np.zeros_like(T_S)
    run = {k: z.copy() for k in ("n", "e", "d", "vn", "ve", "vd", "qx", "qy", "qz")}
    run.update(
        t_us=T_S * 1e6,
        qw=np.ones_like(T_S),
        armed=z.copy(),
        on_ground=z.copy(),
        motor_upper=np.full_like(T_S, 0.7),
        motor_lower=np.full_like(T_S, 0.7),
    )
    for key, value in (
        ("n", n),
        ("e", e),
        ("d", d),
        ("vn", vn),
        ("armed", armed),
        ("on_ground", on_ground),
    ):
        if value is not None:
            run[key] = np.asarray(value, dtype=float)
    if motor is not None:
        run["motor_upper"] = run["motor_lower"] = np.asarray(motor, dtype=float)
    return run


def _record() -> FlightRecord:
    rec = FlightRecord()
    for d in (rec.windows, rec.velocity_cmds, rec.waypoints, rec.statustexts, rec.mode_changes):
        d[1] = []
    return rec


def _flown(run, rec=None, events=(), runs=None) -> Flown:
    return Flown(1, run, runs or {1: run}, rec or _record(), list(events))


def test_hold_error_measures_from_home_at_the_altitude() -> None:
    rec = _record()
    rec.windows[1].append(Window("hold", 5.0, 15.0))
    d = np.where(T_S < 2.0, -0.086, -1.586)  # home: the CG resting 8.6 cm above the floor
    d = d + np.where((T_S > 9.0) & (T_S < 9.1), 0.08, 0.0)
    ok = judge(
        {"kind": "hold_error", "window": "hold", "alt_m": 1.5, "max_m": 0.1}, _flown(_run(d=d), rec)
    )
    assert ok.passed and ok.figure == pytest.approx(0.08)
    bad = judge(
        {"kind": "hold_error", "window": "hold", "alt_m": 1.5, "max_m": 0.05},
        _flown(_run(d=d), rec),
    )
    assert not bad.passed


def test_waypoints_passed_within_a_foot() -> None:
    rec = _record()
    rec.waypoints[1] = [(3.0, 0.0, 0.0), (0.0, 3.0, 0.0)]
    n = np.clip(T_S, 0, 3.0)
    near = judge({"kind": "waypoints_passed"}, _flown(_run(n=n, e=np.where(T_S > 10, 2.8, 0)), rec))
    assert not near.passed  # (0, 3) is never approached closer than 3 m
    e = np.where(T_S > 10, np.clip(T_S - 10, 0, 2.8), 0.0)
    n2 = np.where(T_S > 10, 0.1, n)
    hit = judge({"kind": "waypoints_passed"}, _flown(_run(n=n2, e=e), rec))
    assert hit.passed and hit.figure == pytest.approx(math.hypot(0.1, 0.2), abs=1e-6)


def test_velocity_rms_over_commanded_segments() -> None:
    rec = _record()
    rec.velocity_cmds[1] = [(2.0, 6.0, (0.5, 0.0, 0.0), "ned")]
    vn = np.where((T_S > 1.0) & (T_S < 7.0), 0.45, 0.0)
    v = judge({"kind": "velocity_rms", "max_mps": 0.1, "settle_s": 0.5}, _flown(_run(vn=vn), rec))
    assert v.passed and v.figure == pytest.approx(0.05, abs=1e-3)


def test_event_and_state_criteria() -> None:
    rec = _record()
    rec.windows[1].append(Window("loss", 10.0, 10.0))
    rec.statustexts[1] = [
        (9.0, "Failsafe: offboard lost, holding"),
        (11.0, "Failsafe: offboard lost, holding"),
    ]
    rec.mode_changes[1] = [(0.0, "HOLD"), (10.5, "OFFBOARD"), (10.9, "HOLD")]
    text = judge(
        {"kind": "statustext", "window": "loss", "contains": "offboard lost", "within_s": 1.5},
        _flown(_run(), rec),
    )
    assert text.passed and text.figure == pytest.approx(1.0)
    late = judge(
        {"kind": "statustext", "window": "loss", "contains": "offboard lost", "within_s": 0.5},
        _flown(_run(), rec),
    )
    assert not late.passed
    mode = judge(
        {"kind": "mode_reached", "window": "loss", "mode": "HOLD", "within_s": 1.5},
        _flown(_run(), rec),
    )
    assert mode.passed and mode.figure == pytest.approx(0.9)
    motors = judge(
        {"kind": "motors_off", "at_s": 10.0, "within_s": 0.05},
        _flown(_run(motor=np.where(T_S >= 10.02, 0.0, 0.7))),
    )
    assert motors.passed
    landed = judge(
        {"kind": "landed_disarmed"},
        _flown(_run(armed=np.zeros_like(T_S), on_ground=np.ones_like(T_S))),
    )
    assert landed.passed
    crash = {"event": "crash", "sysid": 1, "kind": "tilt", "t_us": 5, "detail": "90 deg"}
    assert not judge({"kind": "no_crash"}, _flown(_run(), events=[crash])).passed
    assert not judge({"kind": "inside_arena"}, _flown(_run(n=np.full_like(T_S, 6.1)))).passed


def test_min_separation_between_vehicles() -> None:
    a, b = _run(), _run(e=np.full_like(T_S, 0.8))
    v = judge({"kind": "min_separation", "min_m": 1.0}, Flown(1, a, {1: a, 2: b}, _record(), []))
    assert not v.passed and v.figure == pytest.approx(0.8)


def test_unknown_kind_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown criterion kind 'nope'"):
        judge({"kind": "nope"}, _flown(_run()))


def test_task_fitness_is_eq2_of_the_commanded_schedule_on_truth() -> None:
    """A vehicle that flies every commanded velocity 0.1 m/s too fast north scores eq. 2 = 0.01."""
    from design.tasks import TaskConfig, make_instances
    from ultraswarm.pilot import TaskFlight

    commands = make_instances(TaskConfig("velocity", speed_scale=0.3), 7, 1).commands
    assert commands is not None
    cmds = commands[0]
    start_s = 2.0
    rec = _record()
    rec.tasks[1] = [TaskFlight("velocity", 7, 0, 1, 0.3, "x", start_s, start_s + 10.0)]
    edges = [0, *np.flatnonzero(np.any(np.diff(cmds, axis=0) != 0, axis=1)) + 1]
    for a, b in zip(edges, [*edges[1:], len(cmds)], strict=True):
        v = (float(cmds[a, 0]), float(cmds[a, 1]), float(cmds[a, 2]))
        rec.velocity_cmds[1].append((start_s + a * 0.01, start_s + b * 0.01, v, "ned"))
    # Truth at 100 Hz, half a sample late: sample j is the state after episode step j - 200,
    # flown under that step's command.
    k = np.clip(np.arange(len(T_S)) - 200, 0, len(cmds) - 1)
    vel = cmds[k] + np.array([0.1, 0.0, 0.0])
    run = _run(vn=vel[:, 0])
    run["ve"], run["vd"], run["t_us"] = vel[:, 1], vel[:, 2], (T_S + 0.005) * 1e6
    ok = judge({"kind": "task_fitness", "max": 0.0101}, _flown(run, rec))
    assert ok.passed and ok.figure == pytest.approx(0.01, abs=1e-9)
    assert not judge({"kind": "task_fitness", "max": 0.0099}, _flown(run, rec)).passed


def test_task_waypoints_reports_every_miss_and_asks_for_the_first() -> None:
    """Flying straight through the chain's first waypoint and stopping there: miss 0 on the
    first, the others' distances reported; asking for two fails."""
    from design.tasks import TaskConfig, make_instances
    from ultraswarm.pilot import TaskFlight

    inst = make_instances(TaskConfig("waypoint"), 3, 1)
    assert inst.waypoints is not None
    start, wp = inst.start_ned_m[0], inst.waypoints[0]
    rec = _record()
    rec.tasks[1] = [TaskFlight("waypoint", 3, 0, 1, 1.0, "x", 5.0, 15.0)]
    frac = np.clip((T_S - 5.0) / 8.0, 0.0, 1.0)[:, None]
    pos = start + frac * (wp[0] - start)
    run = _run(n=pos[:, 0], e=pos[:, 1], d=pos[:, 2])
    one = judge({"kind": "task_waypoints", "min_visited": 1}, _flown(run, rec))
    assert one.passed and one.figure == pytest.approx(0.0, abs=1e-9)
    misses = [float(np.linalg.norm(w - wp[0])) for w in wp]
    assert one.detail.count(",") >= len(wp) - 1 and f"{misses[1]:.3f}" in one.detail
    assert "visited in order 1 of 6" in one.detail
    assert not judge({"kind": "task_waypoints", "min_visited": 2}, _flown(run, rec)).passed
