"""Flight log: round trip of every record type, dropped-record counting, truncated files, one
file per flight, and a 60 s flight at 100 Hz written and read back."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.commander_api import Event, Severity
from autopilot.flightlog import (
    FlightLogError,
    FlightLogWriter,
    FlightRecorder,
    next_flight_log_path,
    read_flight_log,
)
from autopilot.flightlog import format as fmt
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.nav_state import EstimatorHealth, NavState
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode
from tests.unit.test_commander_sim import PointMassSim

pytestmark = pytest.mark.unit


def _sensor(t_us: int, rng: np.random.Generator, with_mag: bool = True) -> SensorFrame:
    return SensorFrame(
        t_us=t_us,
        frame=t_us // 10_000,
        gyro_frd_radps=rng.normal(0, 0.01, 3),
        accel_frd_mps2=np.array([0.0, 0.0, -9.81]) + rng.normal(0, 0.05, 3),
        mag_frd_gauss=rng.normal(0, 0.3, 3) if with_mag else None,
        sonar_range_m=None if not with_mag else 1.25,
        rotor_speed_radps=(211.5, 230.4),
        battery_voltage_v=11.9,
        battery_current_a=3.2,
    )


def _nav(t_us: int, pos: np.ndarray) -> NavState:
    return NavState(
        t_us=t_us,
        pos_ned_m=pos,
        vel_ned_mps=np.array([0.1, -0.2, 0.3]),
        q_ned_frd=np.array([1.0, 0.0, 0.0, 0.0]),
        euler_rad=np.zeros(3),
        omega_frd_radps=np.array([0.01, 0.02, 0.03]),
        pos_var_m2=np.array([1e-4, 2e-4, 3e-4]),
        health=EstimatorHealth(converged=True, healthy=True, mocap_age_s=0.012, mag_rejected=3),
    )


def test_round_trip_of_every_record_type(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    path = tmp_path / "f.usflog"
    params = {"NAV_ACC_RAD": 0.305, "MPC_XY_CRUISE": 1.0}
    s1, s2 = _sensor(10_000, rng), _sensor(20_000, rng, with_mag=False)
    nav = _nav(10_000, np.array([1.0, -2.0, -1.5]))
    sp_pos = Setpoint(pos_ned_m=np.array([1.0, 2.0, -1.0]), vel_ned_mps=np.zeros(3), yaw_rad=0.5)
    sp_alt = Setpoint(pos_ned_m=np.array([math.nan, math.nan, -1.0]), roll_rad=0.1)
    act = ActuatorFrame(10_000, 0.61, 0.64, -0.1, 0.2, True)
    ev = Event(15_000, Severity.WARNING, "Failsafe: mocap lost, holding")
    with FlightLogWriter(path, params, meta={"airframe": "coax"}) as w:
        w.write_sensors(s1)
        w.write_sensors(s2)
        w.write_nav(nav)
        w.write_setpoint(10_000, sp_pos)
        w.write_setpoint(20_000, sp_alt)
        w.write_setpoint(30_000, Setpoint(idle=True))
        w.write_actuators(act)
        w.write_event(ev)
        w.write_params(25_000, {"NAV_ACC_RAD": 0.5})

    log = read_flight_log(path)
    assert log.params == params and log.meta == {"airframe": "coax"}
    assert log.dropped == 0 and log.truncated_bytes == 0
    sens = log["sensors"]
    assert list(sens["t_us"]) == [10_000, 20_000] and list(sens["frame"]) == [1, 2]
    np.testing.assert_allclose(sens["gyro_frd_radps"][0], s1.gyro_frd_radps, rtol=1e-6)
    np.testing.assert_allclose(sens["mag_frd_gauss"][0], s1.mag_frd_gauss, rtol=1e-6)
    assert np.all(np.isnan(sens["mag_frd_gauss"][1])) and np.isnan(sens["sonar_range_m"][1])
    assert sens["sonar_range_m"][0] == pytest.approx(1.25)
    n = log["nav"]
    np.testing.assert_allclose(n["pos_ned_m"][0], [1.0, -2.0, -1.5])
    np.testing.assert_allclose(n["pos_var_m2"][0], [1e-4, 2e-4, 3e-4], rtol=1e-6)
    assert n["converged"][0] == 1 and n["mag_rejected"][0] == 3
    assert n["mocap_age_s"][0] == pytest.approx(0.012)
    sp = log["setpoint"]
    assert sp["flags"][0] == fmt.SP_POS | fmt.SP_VEL | fmt.SP_YAW
    assert sp["flags"][1] == fmt.SP_POS | fmt.SP_ROLL
    assert sp["flags"][2] == fmt.SP_IDLE
    assert np.isnan(sp["pos_ned_m"][1][0]) and sp["pos_ned_m"][1][2] == -1.0
    assert sp["yaw_rad"][0] == pytest.approx(0.5) and np.isnan(sp["yaw_rad"][1])
    a = log["actuators"]
    assert a["motor_upper"][0] == pytest.approx(0.61) and a["armed"][0] == 1
    assert log.events() == [(15_000, int(Severity.WARNING), ev.text)]
    assert log.params_at(20_000)["NAV_ACC_RAD"] == 0.305
    assert log.params_at(25_000)["NAV_ACC_RAD"] == 0.5
    # The header describes itself: the record sizes add up to the file size exactly.
    sizes = {rt["name"]: rt["size"] for rt in log.header["record_types"]}
    header_len = int.from_bytes(path.read_bytes()[8:12], "little")
    body = sum((1 + sizes[name]) * len(arr) for name, arr in log.records.items())
    assert path.stat().st_size == 8 + 4 + header_len + body


def test_status_records_only_on_change(tmp_path: Path) -> None:
    sim = PointMassSim()
    sim.settle()
    path = tmp_path / "s.usflog"
    with FlightLogWriter(path, {}) as w:
        for _ in range(50):
            sim.step()
            w.write_status(sim.t_us, sim.cmd.status())
        assert sim.cmd.arm(sim.t_us).accepted
        for _ in range(50):
            sim.step()
            w.write_status(sim.t_us, sim.cmd.status())
    st = read_flight_log(path)["status"]
    assert list(st["armed"]) == [0, 1]
    assert st["custom_mode"][1] == FlightMode.HOLD.custom_mode


def test_dropped_records_are_counted_and_logged(tmp_path: Path) -> None:
    """A writer whose thread has not caught up (here: not started) drops past its queue bound
    and says how many in the log."""
    path = tmp_path / "d.usflog"
    w = FlightLogWriter(path, {}, queue_records=100, autostart=False)
    for i in range(250):
        w.write_actuators(ActuatorFrame(i * 10_000, 0.5, 0.5))
    assert w.dropped == 150
    w.start()
    w.close()
    log = read_flight_log(path)
    assert len(log["actuators"]) == 100 and log.dropped == 150
    assert list(log["actuators"]["t_us"][:3]) == [0, 10_000, 20_000]


def test_truncated_file_and_bad_magic(tmp_path: Path) -> None:
    path = tmp_path / "t.usflog"
    with FlightLogWriter(path, {"A": 1.0}) as w:
        for i in range(10):
            w.write_actuators(ActuatorFrame(i, 0.1, 0.2))
    data = path.read_bytes()
    # Cut the closing "dropped" record and half the last actuator record: a crash mid-write.
    cut = data[: -(1 + fmt.DROPPED.dtype.itemsize) - 10]
    path.write_bytes(cut)
    log = read_flight_log(path)
    assert (
        len(log["actuators"]) == 9 and log.truncated_bytes == 1 + fmt.ACTUATORS.dtype.itemsize - 10
    )
    bad = tmp_path / "bad.usflog"
    bad.write_bytes(b"not a log at all")
    with pytest.raises(FlightLogError, match="bad magic"):
        read_flight_log(bad)


def test_closed_writer_refuses_records(tmp_path: Path) -> None:
    w = FlightLogWriter(tmp_path / "c.usflog", {})
    w.close()
    w.close()  # idempotent
    with pytest.raises(ValueError, match="closed"):
        w.write_event(Event(0, Severity.INFO, "x"))
    with pytest.raises(ValueError, match="16 ASCII"):
        FlightLogWriter(tmp_path / "p.usflog", {}).write_params(0, {"A_NAME_FAR_TOO_LONG": 1.0})


def test_one_file_per_flight(tmp_path: Path) -> None:
    rec = FlightRecorder(tmp_path / "logs", system_id=3)
    params = {"X": 1.0}
    for flight in range(2):
        rec.update(flight * 10, armed=False, params=params)
        rec.write_actuators(ActuatorFrame(0))  # ignored: no flight open
        rec.update(flight * 10 + 1, armed=True, params=params)
        rec.write_actuators(ActuatorFrame(flight * 10 + 2, 0.3, 0.3, armed=True))
        rec.update(flight * 10 + 3, armed=False, params=params)
        # The disarming step still belongs to the flight ("Landed, disarmed" must be in it).
        rec.write_event(Event(flight * 10 + 3, Severity.INFO, "Landed, disarmed"))
    rec.close()
    names = [p.name for p in rec.paths]
    assert names == ["sys3_flight0000.usflog", "sys3_flight0001.usflog"]
    assert next_flight_log_path(tmp_path / "logs", 3).name == "sys3_flight0002.usflog"
    assert next_flight_log_path(tmp_path / "logs", 4).name == "sys4_flight0000.usflog"
    for i, p in enumerate(rec.paths):
        log = read_flight_log(p)
        assert list(log["actuators"]["t_us"]) == [i * 10 + 2]
        assert log.meta["armed_t_us"] == i * 10 + 1
        assert log.events() == [(i * 10 + 3, int(Severity.INFO), "Landed, disarmed")]


def test_sixty_second_flight_at_100hz(tmp_path: Path) -> None:
    """Arm, take off, fly a square, land: every 10 ms step logs sensors, nav, setpoint,
    actuators and status; 60 s of sim time are read back complete and in order."""
    from autopilot.commander_api import MissionItem

    rng = np.random.default_rng(11)
    sim = PointMassSim(seed=11)
    sim.settle()
    path = tmp_path / "flight.usflog"
    square = [(2.0, 0.0), (2.0, 2.0), (0.0, 2.0), (0.0, 0.0)]
    items = [MissionItem(i, 16, np.array([x, y, -1.5])) for i, (x, y) in enumerate(square)]
    assert sim.cmd.set_mission(items).accepted
    steps = 6000
    nav_pos = np.empty((steps, 3))
    params = {name: sim.registry[name] for name in sim.registry}
    logged_events = 0
    # The queue holds the whole flight so that no record can drop on a busy machine.
    with FlightLogWriter(path, params, queue_records=6 * steps) as w:
        assert sim.cmd.arm(sim.t_us).accepted
        assert sim.cmd.mission_start(sim.t_us).accepted
        for k in range(steps):
            sp = sim.step()
            nav = sim.nav()
            nav_pos[k] = nav.pos_ned_m
            w.write_sensors(_sensor(sim.t_us, rng))
            w.write_nav(nav)
            w.write_setpoint(sim.t_us, sp)
            w.write_actuators(ActuatorFrame(sim.t_us, 0.6, 0.62, 0.0, 0.0, sim.cmd.armed))
            w.write_status(sim.t_us, sim.cmd.status())
            for ev in sim.events[logged_events:]:
                w.write_event(ev)
            logged_events = len(sim.events)
            if k == 3000:
                sim.registry.set("MPC_XY_CRUISE", 0.8)
                w.write_params(sim.t_us, {"MPC_XY_CRUISE": 0.8})
    log = read_flight_log(path)
    assert log.dropped == 0 and log.params == params
    for name in ("sensors", "nav", "setpoint", "actuators"):
        t = log[name]["t_us"]
        assert len(t) == steps, name
        assert np.all(np.diff(t) == 10_000), name
    assert (log["nav"]["t_us"][-1] - log["nav"]["t_us"][0]) * 1e-6 == pytest.approx(59.99)
    np.testing.assert_allclose(log["nav"]["pos_ned_m"], nav_pos, atol=1e-5)
    assert log.params_at(int(log["nav"]["t_us"][-1]))["MPC_XY_CRUISE"] == pytest.approx(0.8)
    texts = [e[2] for e in log.events()]
    assert "Mode MISSION" in texts and "Mission complete" in texts
    assert set(log["status"]["custom_mode"]) >= {FlightMode.MISSION.custom_mode}


def test_summary_command_reads_a_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from autopilot.flightlog.__main__ import main

    path = tmp_path / "x.usflog"
    with FlightLogWriter(path, {}) as w:
        w.write_actuators(ActuatorFrame(1_000_000))
        w.write_event(Event(3_500_000, Severity.INFO, "Armed"))
    assert main([str(path), "--events"]) == 0
    out = capsys.readouterr().out
    assert "2.50 s, 0 dropped" in out and "Armed" in out
    assert main([str(tmp_path / "missing.usflog")]) == 1


def test_an_open_log_is_readable_while_the_flight_goes_on(tmp_path: Path) -> None:
    """The writer hands its buffer to the OS once caught up: a reader (or a crash) sees all but
    the last few hundred records without close()."""
    import time

    path = tmp_path / "live.usflog"
    w = FlightLogWriter(path, {})
    for i in range(1000):
        w.write_actuators(ActuatorFrame(i * 10_000, 0.5, 0.5))
    deadline = time.monotonic() + 10.0  # wall-clock guard only; the judged figure is a count
    while w.written < 1000 and time.monotonic() < deadline:
        time.sleep(0.01)
    live = read_flight_log(path)
    assert len(live["actuators"]) >= 1000 - 256
    w.close()
    assert len(read_flight_log(path)["actuators"]) == 1000
