"""The real MAVProxy (1.8.75, pymavlink 2.4.50) flies our vehicle in SITL at real time.

MAVProxy runs as a subprocess with its console on a pipe (tests/interop/mavproxy_driver.py); the
tests type the commands an operator would. What each command puts on the wire was read from
MAVProxy's modules (docs/interop.md has the file references):

- `arm throttle`      mavproxy_arm.py: COMMAND_LONG COMPONENT_ARM_DISARM p1=1 p2=0
- `disarm`            mavproxy_arm.py: COMMAND_LONG COMPONENT_ARM_DISARM p1=0 to component 0
- `takeoff ALT`       mavproxy_cmdlong.py: COMMAND_LONG NAV_TAKEOFF p7=ALT, p1..p6 = 0
- `velocity X Y Z`    mavproxy_cmdlong.py: one SET_POSITION_TARGET_LOCAL_NED, frame 8 (BODY_NED),
                      type_mask 4039 (velocity only; bit 9 "force" set), per command typed
- `mode N`            mavproxy_mode.py -> mavutil.set_mode_apm (autopilot GENERIC):
                      COMMAND_LONG DO_SET_MODE p1=1 (CUSTOM_MODE_ENABLED), p2=N
- `mode NAME`         as `mode N`, N from mavutil.mode_mapping_byname(MAV_TYPE_COAXIAL), which is
                      ArduCopter's table (mavutil.AP_MAV_TYPE_MODE_MAP)
- `wp load FILE`      mission_item_protocol.py: MISSION_COUNT, then MISSION_ITEM_INT for each
                      MISSION_REQUEST(_INT) addressed to 255/230, home item at seq 0 included
- `long MISSION_START` mavproxy_cmdlong.py cmd_long: COMMAND_LONG MISSION_START, params 0
- `param set` / `param fetch NAME`  mavproxy_param.py over pymavlink's mavparm (C-cast floats)

Judged by the vehicle's own reports (an observer on the other GCS port, vehicle clock) and by
the SITL truth log.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

from flightcore.geodesy import GeodeticOrigin
from sitl.truth_log import read_truth_log
from tests.interop.mavproxy_driver import MavproxyConsole
from tests.interop.observer import VehicleObserver, px4_custom_mode
from tests.interop.truth import track_of, visited_within
from tests.sitl_harness import running_sitl

pytestmark = pytest.mark.interop

DATA = Path(__file__).parent / "data"
MISSION_FILE = DATA / "arena_l_then_land.waypoints"

# PX4-layout custom modes (docs/mavlink_contract.md "Identity"), typed as numbers at MAVProxy's
# prompt.
MODE_OFFBOARD = px4_custom_mode(6)
MODE_HOLD = px4_custom_mode(4, 3)
MODE_MISSION = px4_custom_mode(4, 4)
MODE_LAND = px4_custom_mode(4, 6)

TAKEOFF_ALT_M = 1.5
ALT_TOLERANCE_M = 0.2
VELOCITY_MPS = 0.3
VELOCITY_DURATION_S = 3.0
# MAVProxy sends one setpoint per `velocity` command; an operator script repeats it well inside
# the vehicle's 1.0 s setpoint-loss timeout.
VELOCITY_REPEAT_S = 0.2
VISIT_RADIUS_M = 0.305  # the paper's waypoint visit criterion (docs/reference.md), judged on truth
WALL_GUARD_S = 20.0
PREARM_HEALTH_BIT = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
# One `param show` line: mavproxy_param.py param_show prints "%-16.16s %s" (name, value).
PARAM_LINE = re.compile(r"(?:^|> )([A-Z][A-Z0-9_]{0,15})\s+(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*$")


def _wait_ready_and_arm(mp: MavproxyConsole, obs: VehicleObserver) -> None:
    mp.wait_output(r"Detected vehicle 1:1|online system 1", 30.0)
    obs.wait_for(
        "SYS_STATUS prearm check healthy",
        lambda o: bool(
            o.reports("SYS_STATUS")
            and o.require("SYS_STATUS").onboard_control_sensors_health & PREARM_HEALTH_BIT
        ),
        30.0,
    )
    mp.command("arm throttle")
    obs.wait_for("HEARTBEAT armed after `arm throttle`", lambda o: o.armed() is True, 5.0)


def _take_off(mp: MavproxyConsole, obs: VehicleObserver, alt_m: float = TAKEOFF_ALT_M) -> None:
    mp.command(f"takeoff {alt_m}")
    obs.wait_for(
        f"LOCAL_POSITION_NED within {ALT_TOLERANCE_M} m of {alt_m} m up",
        lambda o: (
            o.position_ned_m() is not None and abs(-o.position_ned_m()[2] - alt_m) < ALT_TOLERANCE_M
        ),
        WALL_GUARD_S,
    )
    obs.wait_vehicle_time(1.5, WALL_GUARD_S)
    assert abs(-obs.position_ned_m()[2] - alt_m) < ALT_TOLERANCE_M, obs.describe()


def _set_mode(mp: MavproxyConsole, obs: VehicleObserver, custom_mode: int, what: str) -> None:
    mp.command(f"mode {custom_mode}")
    obs.wait_for(
        f"HEARTBEAT custom_mode {what} ({custom_mode})",
        lambda o: o.custom_mode() == custom_mode,
        5.0,
    )


def _fly_body_velocity(mp: MavproxyConsole, obs: VehicleObserver) -> tuple[float, float, float]:
    """`velocity 0.3 0 0` (body forward) for 3 s of vehicle time; (t_start, t_end, yaw_rad)."""
    yaw_rad = float(obs.require("ATTITUDE").yaw)
    cmd = f"velocity {VELOCITY_MPS} 0 0"
    for _ in range(3):  # setpoints must be fresh before OFFBOARD is accepted (contract)
        mp.command(cmd)
        time.sleep(VELOCITY_REPEAT_S)
    mp.command(f"mode {MODE_OFFBOARD}")
    t_start = obs.vehicle_time_s
    deadline = time.monotonic() + WALL_GUARD_S
    while obs.vehicle_time_s < t_start + VELOCITY_DURATION_S:
        assert time.monotonic() < deadline, obs.describe()
        mp.command(cmd)
        time.sleep(VELOCITY_REPEAT_S)
    t_end = obs.vehicle_time_s
    modes = {int(r.msg.custom_mode) for r in obs.reports("HEARTBEAT", t_start + 0.5)}
    modes = {m for m in modes if m}  # reports stamped inside the window
    if MODE_OFFBOARD not in modes:
        said = [ln for ln in mp.output().splitlines() if "AP:" in ln or "COMMAND_ACK" in ln]
        raise AssertionError(
            f"never in OFFBOARD during `velocity`: {modes}; {obs.describe()}; MAVProxy: {said[-6:]}"
        )
    _set_mode(mp, obs, MODE_HOLD, "HOLD")
    return t_start, t_end, yaw_rad


def _check_body_velocity(obs: VehicleObserver, t0: float, t1: float, yaw_rad: float) -> None:
    fwd = np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
    right = np.array([-math.sin(yaw_rad), math.cos(yaw_rad)])
    lp = [r.msg for r in obs.reports("LOCAL_POSITION_NED", t0 + 0.5 * (t1 - t0))]
    lp = [m for m in lp if m.time_boot_ms / 1000.0 <= t1]
    assert len(lp) >= 5, f"only {len(lp)} LOCAL_POSITION_NED in the velocity window"
    v = np.array([[m.vx, m.vy] for m in lp]).mean(axis=0)
    print(f"figure: MAVProxy velocity reported forward {v @ fwd:.3f} m/s, right {v @ right:+.3f}")
    assert float(v @ fwd) == pytest.approx(VELOCITY_MPS, abs=0.07), (v, yaw_rad, obs.describe())
    assert abs(float(v @ right)) < 0.07, (v, yaw_rad)


def _check_origin_matches_file(obs: VehicleObserver) -> tuple[float, float, float]:
    """The hand-written mission file assumes the vehicle's default geodetic origin."""
    obs.wait_for("GPS_GLOBAL_ORIGIN", lambda o: o.latest("GPS_GLOBAL_ORIGIN") is not None, 10.0)
    o = obs.require("GPS_GLOBAL_ORIGIN")
    lat, lon, alt = o.latitude / 1e7, o.longitude / 1e7, o.altitude / 1000.0
    home = MISSION_FILE.read_text().splitlines()[1].split("\t")
    assert (float(home[8]), float(home[9]), float(home[10])) == pytest.approx(
        (lat, lon, alt), abs=1e-6
    ), f"{MISSION_FILE.name} was written for origin {home[8:11]}, vehicle has {(lat, lon, alt)}"
    return lat, lon, alt


def _mission_targets_ned(origin: tuple[float, float, float], home_d_m: float) -> list[np.ndarray]:
    """NED of the file's items 1..3 (relative altitudes above home)."""
    targets = []
    geo = GeodeticOrigin(origin[0], origin[1], 0.0)
    for line in MISSION_FILE.read_text().splitlines()[2:]:
        f = line.split("\t")
        n, e, _ = geo.to_ned(float(f[8]), float(f[9]), 0.0)
        targets.append(np.array([n, e, home_d_m - float(f[10])]))
    return targets


def _wpl_rows(path: Path) -> list[list[str]]:
    lines = path.read_text().splitlines()
    assert lines[0].strip() == "QGC WPL 110", f"{path}: header {lines[0]!r}"
    return [ln.split() for ln in lines[1:] if ln.strip()]


def _check_download_matches_file(mp: MavproxyConsole, path: Path) -> None:
    """`wp save FILE` downloads the mission (MISSION_REQUEST_LIST ...) and writes QGC WPL 110
    (mission_item_protocol.py save_waypoints); its navigation items must be the file's."""
    mark = mp.mark()
    mp.command(f"wp save {path}")
    mp.wait_output(r"Saved \d+ waypoints to", 10.0, after=mark)
    sent, got = _wpl_rows(MISSION_FILE)[1:], _wpl_rows(path)
    # The vehicle may or may not put a home item at seq 0 (ArduPilot style); compare the rest.
    got = got[-len(sent) :]
    assert len(got) == len(sent), (sent, got)
    for a, b in zip(sent, got, strict=True):
        assert int(b[3]) == int(a[3]), (a, b)  # command
        # pymavlink's MAVWPLoader.save writes lat/lon with %f: rounded to 1e-6 deg (about 0.1 m).
        assert abs(float(b[8]) - float(a[8])) <= 5.1e-7, (a, b)
        assert abs(float(b[9]) - float(a[9])) <= 5.1e-7, (a, b)
        assert float(b[10]) == pytest.approx(float(a[10]), abs=0.01), (a, b)


def test_mavproxy_arm_takeoff_velocity_mission_land(tmp_path: Path) -> None:
    with (
        running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
        VehicleObserver(sitl.mavsdk_port) as obs,
        MavproxyConsole(sitl.gcs_port, tmp_path) as mp,
    ):
        _wait_ready_and_arm(mp, obs)
        origin = _check_origin_matches_file(obs)
        home_d_m = float(obs.require("HOME_POSITION").z)
        _take_off(mp, obs)
        t0, t1, yaw_rad = _fly_body_velocity(mp, obs)
        _check_body_velocity(obs, t0, t1, yaw_rad)

        mark = mp.mark()
        mp.command(f"wp load {MISSION_FILE}")
        mp.wait_output(r"Sent all 4 waypoints", 10.0, after=mark)
        # mavproxy_link.py prints every MISSION_ACK it gets.
        ack = mp.wait_output(r"Got MISSION_ACK: TYPE_MISSION: (\w+)", 5.0, after=mark)
        assert ack.group(1) == "ACCEPTED", mp.output().splitlines()[mark:]
        _check_download_matches_file(mp, tmp_path / "downloaded.waypoints")
        t_mission = obs.vehicle_time_s
        mp.command("long MISSION_START")
        obs.wait_for("HEARTBEAT in MISSION", lambda o: o.custom_mode() == MODE_MISSION, 5.0)
        obs.wait_for(
            "MISSION_ITEM_REACHED 1 and 2",
            lambda o: {1, 2} <= set(o.reached_seqs(t_mission)),
            40.0,
        )
        obs.wait_for("landed after the mission's NAV_LAND", lambda o: o.landed_state() == 1, 30.0)
        mp.command("disarm")
        obs.wait_for("HEARTBEAT disarmed", lambda o: o.armed() is False, 5.0)

    _, runs = read_truth_log(tmp_path / "sitl")
    tr = track_of(runs, 1)
    win = (tr.t_s >= t0) & (tr.t_s <= t1)
    fwd = np.array([math.cos(yaw_rad), math.sin(yaw_rad)])
    moved = (tr.pos_ned_m[win, :2][-1] - tr.pos_ned_m[win, :2][0]) @ fwd
    print(f"figure: MAVProxy velocity body-forward true travel {moved:.3f} m in {t1 - t0:.2f} s")
    assert 0.6 < moved < 1.05, f"body-forward travel {moved:.2f} m for 0.3 m/s x 3 s"
    after = tr.t_s >= t_mission
    targets = _mission_targets_ned(origin, home_d_m)
    for i, target in enumerate(targets[:2], start=1):
        dist = visited_within(tr.pos_ned_m[after], target)
        print(f"figure: MAVProxy mission item {i} closest true approach {dist:.3f} m")
        assert dist <= VISIT_RADIUS_M, f"item {i} at {target}: closest true approach {dist:.3f} m"
    land_err = np.linalg.norm(tr.pos_ned_m[-1, :2] - targets[2][:2])
    print(f"figure: MAVProxy NAV_LAND true touchdown error {land_err:.3f} m")
    assert land_err <= VISIT_RADIUS_M, f"landed {land_err:.2f} m from the NAV_LAND item"
    assert tr.on_ground[-1] and not tr.armed[-1], "vehicle not landed and disarmed at the end"


def test_mavproxy_param_fetch_set(tmp_path: Path) -> None:
    with (
        running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
        MavproxyConsole(sitl.gcs_port, tmp_path) as mp,
    ):
        mp.wait_output(r"Detected vehicle 1:1|online system 1", 30.0)
        got = mp.wait_output(r"Received (\d+) parameters", 30.0)
        count = int(got.group(1))
        assert count > 0
        mark = mp.mark()
        mp.command("param show *")
        mp.wait_output(PARAM_LINE.pattern, 5.0, after=mark)
        time.sleep(0.5)  # let the whole listing arrive
        values = {}
        for line in mp.output().splitlines()[mark:]:
            m = PARAM_LINE.search(line)
            if m:
                values[m.group(1)] = float(m.group(2))
        assert len(values) == count, f"`param show *` listed {len(values)} of {count}"
        pool = sorted(n for n, v in values.items() if v > 0 and n.endswith(("_P", "_I", "_D")))
        pool = pool or sorted(n for n, v in values.items() if v > 0)
        name = pool[0]
        new = values[name] * 0.9
        mark = mp.mark()
        mp.command(f"param set {name} {new:.6g}")
        time.sleep(1.0)
        mp.command(f"param fetch {name}")
        got = mp.wait_output(rf"{name} = ([-0-9.e+]+)", 10.0, after=mark)
        assert float(got.group(1)) == pytest.approx(float(f"{new:.6g}"), rel=1e-6)


# MAVProxy resolves `mode NAME` for a GENERIC autopilot of MAV_TYPE_COAXIAL through ArduCopter's
# table (pymavlink mavutil.AP_MAV_TYPE_MODE_MAP) and sends DO_SET_MODE with the bare base mode;
# in the air the vehicle reads those numbers as ArduCopter's (docs/interop.md, "Identity").
# Typed in flight, in this order, with the mode each must select (None: MAVProxy itself refuses
# the name and the vehicle stays where it was). `rtl` is `mode RTL` (mavproxy_mode.py
# unknown_command); `land` is DO_LAND_START (mavproxy_misc.py cmd_land).
NAMES_IN_FLIGHT: tuple[tuple[str, int | None], ...] = (
    ("mode ALT_HOLD", px4_custom_mode(2)),
    ("mode POSHOLD", px4_custom_mode(3)),
    ("mode LOITER", MODE_HOLD),
    ("mode HOLD", None),  # not in ArduCopter's table: "Unknown mode HOLD"
    ("mode RTL", px4_custom_mode(4, 5)),
    ("mode GUIDED", MODE_HOLD),
    ("rtl", px4_custom_mode(4, 5)),
    ("mode LOITER", MODE_HOLD),
    ("mode LAND", MODE_LAND),
    ("mode GUIDED", MODE_HOLD),
    ("land", MODE_LAND),
    ("mode LOITER", MODE_HOLD),
    ("mode AUTO", MODE_MISSION),  # runs the loaded mission, which ends with NAV_LAND
)


# The name sequence lands twice (`mode LAND`, `land`), each for as long as MAVProxy takes to
# switch plus a second. From 1.5 m the vehicle touches down after 4.3 s of LAND in all
# (MPC_Z_VEL_DN to 1 m, then MPC_LAND_SPEED), and a slow MAVProxy on a loaded machine used
# them up: touchdown, after which `mode AUTO` (ArduCopter's 3) is PX4's POSCTL on the ground, as
# the contract says. From 3 m it takes 7.3 s.
NAMES_TAKEOFF_ALT_M = 3.0


def test_mavproxy_mode_names_select_the_expected_modes_in_flight(tmp_path: Path) -> None:
    selected, wrong = [], []
    with (
        running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
        VehicleObserver(sitl.mavsdk_port) as obs,
        MavproxyConsole(sitl.gcs_port, tmp_path) as mp,
    ):
        _wait_ready_and_arm(mp, obs)
        mp.command(f"wp load {MISSION_FILE}")
        mp.wait_output(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 20.0)
        _take_off(mp, obs, NAMES_TAKEOFF_ALT_M)
        for line, expected in NAMES_IN_FLIGHT:
            before = obs.custom_mode()
            mark = mp.mark()
            mp.command(line)
            if expected is None:
                mp.wait_output(r"Unknown mode", 5.0, after=mark)
                obs.wait_vehicle_time(1.0, WALL_GUARD_S)
                ok = obs.custom_mode() == before
            else:
                try:
                    obs.wait_for(f"`{line}`", lambda o, e=expected: o.custom_mode() == e, 5.0)
                    ok = True
                except AssertionError:
                    ok = False
                obs.wait_vehicle_time(1.0, WALL_GUARD_S)  # let it fly that mode a little
            (selected if ok else wrong).append(f"`{line}` -> {obs.custom_mode()}")
        obs.wait_for("disarmed after the mission's NAV_LAND", lambda o: o.armed() is False, 60.0)
    n = len(NAMES_IN_FLIGHT)
    print(f"figure: MAVProxy names selecting the expected mode: {len(selected)}/{n}")
    assert not wrong, f"wrong: {wrong}; right: {selected}"
    _header, runs = read_truth_log(sitl.log_dir)
    track = track_of(runs, 1)
    radius_m = np.hypot(track.pos_ned_m[:, 0], track.pos_ned_m[:, 1])
    assert radius_m.max() < 6.0 and -track.pos_ned_m[:, 2].min() < 6.0  # inside the arena
    assert track.on_ground[-1] and not track.armed[-1]
