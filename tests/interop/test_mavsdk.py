"""MAVSDK v4 (native binding) flies our vehicle in SITL at real time.

MAVSDK keeps wall-clock timeouts, so SITL runs at speed 1. Each test starts its own SITL with one
vehicle (system id 1), drives it only through MAVSDK's public plugins (action, telemetry, offboard,
mission, param) and judges by what the vehicle reported (a passive observer on the other GCS port,
on the vehicle's clock) and, at the end, by the SITL truth log (what really flew).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable
from pathlib import Path

import numpy as np
import pytest
from mavsdk.asyncio import MavsdkError
from mavsdk.asyncio.plugins.mission import MissionItem, MissionPlan
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.offboard import VelocityNedYaw
from mavsdk.asyncio.plugins.param import ParamError
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState

from autopilot.guidance.offboard import OFFBOARD_PARAMS
from flightcore.geodesy import GeodeticOrigin
from sitl.truth_log import read_truth_log
from tests.interop.mavsdk_session import MavsdkSession, first_where, mavsdk_session
from tests.interop.observer import VehicleObserver
from tests.interop.truth import track_of, visited_within
from tests.sitl_harness import running_sitl

pytestmark = pytest.mark.interop

TAKEOFF_ALT_M = 1.5
ALT_TOLERANCE_M = 0.2  # hover altitude held within this of the target (estimate and truth)
OFFBOARD_SPEED_MPS = 0.3
OFFBOARD_DURATION_S = 3.0
SETPOINT_PERIOD_S = 0.05  # MAVSDK users stream setpoints at 20 Hz (docs/mavlink_contract.md)
VISIT_RADIUS_M = 0.305  # the paper's waypoint visit criterion (docs/reference.md), judged on truth
WALL_GUARD_S = 20.0  # wall-clock guard for any one phase at speed 1


async def _act(what: str, call: Awaitable[object], obs: VehicleObserver) -> None:
    """Await one MAVSDK action; its error becomes an AssertionError with the vehicle's state."""
    try:
        await call
    except MavsdkError as exc:
        raise AssertionError(f"MAVSDK {what} failed: {exc}; {obs.describe()}") from exc


async def _wait_healthy_and_armable(s: MavsdkSession) -> None:
    # health_all_ok needs GPS and home: a mocap-only vehicle passes on local position health and
    # is_armable (docs/mavlink_contract.md "MAVSDK health").
    await first_where(
        s.telemetry.subscribe_health(),
        lambda h: h.is_local_position_ok and h.is_armable,
        WALL_GUARD_S,
        "health with is_local_position_ok and is_armable",
    )


async def _arm_and_take_off(s: MavsdkSession, obs: VehicleObserver) -> None:
    await s.action.set_takeoff_altitude(TAKEOFF_ALT_M)
    assert await s.action.get_takeoff_altitude() == pytest.approx(TAKEOFF_ALT_M)
    await _act("action.arm()", s.action.arm(), obs)
    await first_where(s.telemetry.subscribe_armed(), bool, 5.0, "armed=True")
    obs.wait_for("HEARTBEAT armed", lambda o: o.armed() is True, 5.0)
    await _act("action.takeoff()", s.action.takeoff(), obs)
    await first_where(
        s.telemetry.subscribe_in_air(), bool, WALL_GUARD_S, "in_air=True after takeoff"
    )
    obs.wait_for(
        f"LOCAL_POSITION_NED within {ALT_TOLERANCE_M} m of {TAKEOFF_ALT_M} m up",
        lambda o: (
            o.position_ned_m() is not None
            and abs(-o.position_ned_m()[2] - TAKEOFF_ALT_M) < ALT_TOLERANCE_M
        ),
        WALL_GUARD_S,
    )
    # Settle: the climb overshoots a little before hold takes over.
    obs.wait_vehicle_time(1.5, WALL_GUARD_S)
    _, _, z = obs.position_ned_m()
    assert abs(-z - TAKEOFF_ALT_M) < ALT_TOLERANCE_M, obs.describe()


async def _land_and_disarm(s: MavsdkSession, obs: VehicleObserver) -> None:
    await _act("action.land()", s.action.land(), obs)
    await first_where(
        s.telemetry.subscribe_landed_state(),
        lambda st: st == LandedState.ON_GROUND,
        30.0,
        "landed_state ON_GROUND after land",
        obs.describe,
    )
    obs.wait_for(
        "EXTENDED_SYS_STATE landed_state ON_GROUND",
        lambda o: o.landed_state() == 1,  # MAV_LANDED_STATE_ON_GROUND
        5.0,
    )
    # The vehicle may disarm on its own after landing; a disarm then must still be accepted.
    await _act("action.disarm()", s.action.disarm(), obs)
    obs.wait_for("HEARTBEAT disarmed", lambda o: o.armed() is False, 5.0)


def test_mavsdk_discovers_vehicle_and_reads_identity(tmp_path: Path) -> None:
    async def run() -> None:
        with (
            running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
            VehicleObserver(sitl.gcs_port) as obs,
        ):
            async with mavsdk_session(sitl.mavsdk_port) as s:
                assert await s.system.get_system_id() == 1
                assert await s.system.has_autopilot()
                assert int(await s.system.autopilot_type()) == 3  # mavsdk.Autopilot.GENERIC
                await _wait_healthy_and_armable(s)
                mode = await first_where(
                    s.telemetry.subscribe_flight_mode(),
                    lambda m: m != FlightMode.UNKNOWN,
                    5.0,
                    "a known flight mode",
                )
                assert mode in (FlightMode.HOLD, FlightMode.READY, FlightMode.POSCTL), mode
                home = await first_where(
                    s.telemetry.subscribe_home(),
                    lambda h: math.isfinite(h.latitude_deg) and h.latitude_deg != 0.0,
                    10.0,
                    "home position",
                )
                assert abs(home.relative_altitude_m) < 0.1, home
                # MAVSDK's lat/lon (GLOBAL_POSITION_INT) is the vehicle's arena NED seen through
                # GPS_GLOBAL_ORIGIN: convert back here, independently of the vehicle's code.
                pos = await first_where(
                    s.telemetry.subscribe_position(),
                    lambda p: math.isfinite(p.latitude_deg) and p.latitude_deg != 0.0,
                    5.0,
                    "position",
                )
                obs.wait_for(
                    "GPS_GLOBAL_ORIGIN", lambda o: o.latest("GPS_GLOBAL_ORIGIN") is not None, 5.0
                )
                origin = obs.require("GPS_GLOBAL_ORIGIN")
                n, e, _ = GeodeticOrigin(origin.latitude / 1e7, origin.longitude / 1e7, 0.0).to_ned(
                    pos.latitude_deg, pos.longitude_deg, 0.0
                )
                ned = obs.position_ned_m()
                assert ned is not None
                # The vehicle rests, so the two messages agree to the estimate's noise.
                assert math.hypot(n - ned[0], e - ned[1]) < 0.05, ((n, e), ned)
                alt_amsl_m = origin.altitude / 1000.0 - ned[2]
                assert pos.absolute_altitude_m == pytest.approx(alt_amsl_m, abs=0.05)

    asyncio.run(run())


def test_mavsdk_discovers_every_vehicle_of_a_flock(tmp_path: Path) -> None:
    """Two vehicles on one MAVSDK port: two systems, ids 1 and 2, each an autopilot."""

    async def run() -> None:
        with running_sitl(tmp_path, vehicles=2, speed="1") as sitl:
            async with mavsdk_session(sitl.mavsdk_port) as s:
                deadline = asyncio.get_running_loop().time() + 15.0
                systems = await s.mavsdk.get_systems()
                while len(systems) < 2 and asyncio.get_running_loop().time() < deadline:
                    await asyncio.sleep(0.2)
                    systems = await s.mavsdk.get_systems()
                ids = sorted([await x.get_system_id() for x in systems])
                assert ids == [1, 2], ids
                for x in systems:
                    assert await x.has_autopilot()

    asyncio.run(run())


GOTO_EAST_M = 1.5


def test_mavsdk_goto_location_and_return_to_launch(tmp_path: Path) -> None:
    """Action plugin beyond takeoff: goto_location (DO_REPOSITION, absolute altitude) to a point
    1.5 m east, then return_to_launch, which must bring the vehicle home and land it."""

    async def run() -> tuple[tuple[float, float, float], float, tuple[float, float]]:
        with (
            running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
            VehicleObserver(sitl.gcs_port) as obs,
        ):
            async with mavsdk_session(sitl.mavsdk_port) as s:
                await _wait_healthy_and_armable(s)
                await _arm_and_take_off(s, obs)
                here = await first_where(
                    s.telemetry.subscribe_position(), lambda p: True, 5.0, "position"
                )
                lat, lon, _ = GeodeticOrigin(
                    here.latitude_deg, here.longitude_deg, 0.0
                ).to_geodetic((0.0, GOTO_EAST_M, 0.0))
                ned = obs.position_ned_m()
                target = (ned[0], ned[1] + GOTO_EAST_M, ned[2])
                t_goto = obs.vehicle_time_s
                await _act(
                    "action.goto_location()",
                    s.action.goto_location(lat, lon, here.absolute_altitude_m, float("nan")),
                    obs,
                )
                obs.wait_for(
                    f"LOCAL_POSITION_NED within {VISIT_RADIUS_M} m of the goto target {target}",
                    lambda o: math.dist(o.position_ned_m(), target) < VISIT_RADIUS_M,
                    WALL_GUARD_S,
                )
                await _act("action.return_to_launch()", s.action.return_to_launch(), obs)
                await first_where(
                    s.telemetry.subscribe_flight_mode(),
                    lambda m: m == FlightMode.RETURN_TO_LAUNCH,
                    3.0,
                    "flight mode RETURN_TO_LAUNCH",
                    obs.describe,
                )
                obs.wait_for("landed after return", lambda o: o.landed_state() == 1, 40.0)
                home = obs.require("HOME_POSITION")
                await _act("action.disarm()", s.action.disarm(), obs)
                obs.wait_for("HEARTBEAT disarmed", lambda o: o.armed() is False, 5.0)
        return target, t_goto, (float(home.x), float(home.y))

    target, t_goto, home_ne = asyncio.run(run())
    _, runs = read_truth_log(tmp_path / "sitl")
    tr = track_of(runs, 1)
    after = tr.t_s >= t_goto
    dist = visited_within(tr.pos_ned_m[after], np.array(target))
    home_err = math.dist(tr.pos_ned_m[-1, :2], home_ne)
    print(f"figure: MAVSDK goto closest true approach {dist:.3f} m, RTL touchdown {home_err:.3f} m")
    assert dist <= VISIT_RADIUS_M, f"goto target: closest true approach {dist:.3f} m"
    assert home_err <= VISIT_RADIUS_M, f"RTL landed {home_err:.3f} m from home"
    assert tr.on_ground[-1] and not tr.armed[-1], "vehicle not landed and disarmed at the end"


def test_mavsdk_takeoff_offboard_velocity_land(tmp_path: Path) -> None:
    async def run() -> tuple[float, float]:
        with (
            running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
            VehicleObserver(sitl.gcs_port) as obs,
        ):
            async with mavsdk_session(sitl.mavsdk_port) as s:
                await _wait_healthy_and_armable(s)
                await _arm_and_take_off(s, obs)

                # Offboard needs a setpoint before start (MAVSDK refuses otherwise) and the
                # vehicle a stream (PX4's entry rule): after the first set_*, MAVSDK itself
                # repeats the last setpoint at 20 Hz, so half a second gives about ten.
                hold = VelocityNedYaw(0.0, 0.0, 0.0, 0.0)
                go = VelocityNedYaw(OFFBOARD_SPEED_MPS, 0.0, 0.0, 0.0)
                await s.offboard.set_velocity_ned(hold)
                obs.wait_vehicle_time(0.5, 5.0)
                await _act("offboard.start()", s.offboard.start(), obs)
                await first_where(
                    s.telemetry.subscribe_flight_mode(),
                    lambda m: m == FlightMode.OFFBOARD,
                    3.0,
                    "flight mode OFFBOARD",
                    obs.describe,
                )
                t_start = obs.vehicle_time_s
                while obs.vehicle_time_s < t_start + OFFBOARD_DURATION_S:
                    await s.offboard.set_velocity_ned(go)
                    await asyncio.sleep(SETPOINT_PERIOD_S)
                t_end = obs.vehicle_time_s
                for _ in range(10):
                    await s.offboard.set_velocity_ned(hold)
                    await asyncio.sleep(SETPOINT_PERIOD_S)
                await _act("offboard.stop()", s.offboard.stop(), obs)
                assert not await s.offboard.is_active()
                _check_offboard_reports(obs, t_start, t_end)
                await _land_and_disarm(s, obs)
        return t_start, t_end

    t_start, t_end = asyncio.run(run())
    _check_offboard_truth(tmp_path / "sitl", t_start, t_end)


def _check_offboard_reports(obs: VehicleObserver, t_start: float, t_end: float) -> None:
    """Second half of the window: the vehicle's own velocity estimate tracks the command."""
    lp = [r.msg for r in obs.reports("LOCAL_POSITION_NED", t_start + 0.5 * (t_end - t_start))]
    lp = [m for m in lp if m.time_boot_ms / 1000.0 <= t_end]
    assert len(lp) >= 5, f"only {len(lp)} LOCAL_POSITION_NED in the offboard window"
    vn = np.mean([m.vx for m in lp])
    ve = np.mean([m.vy for m in lp])
    series = _velocity_series(obs, t_start, t_end)
    assert vn == pytest.approx(OFFBOARD_SPEED_MPS, abs=0.07), (vn, series)
    assert abs(ve) < 0.07, (ve, series)
    assert all(abs(-m.z - TAKEOFF_ALT_M) < ALT_TOLERANCE_M for m in lp), obs.describe()


def _velocity_series(obs: VehicleObserver, t0: float, t1: float) -> str:
    """LOCAL_POSITION_NED (t, vx, vy) at about 4 Hz from t0 - 1 s to t1 + 1 s, for diagnosis."""
    out, last = [], -1.0
    for r in obs.reports("LOCAL_POSITION_NED", t0 - 1.0):
        m = r.msg
        t = m.time_boot_ms / 1000.0
        if t > t1 + 1.0:
            break
        if t - last >= 0.25:
            out.append(f"{t - t0:+.2f}s:({m.vx:+.2f},{m.vy:+.2f})")
            last = t
    return " ".join(out)


def _check_offboard_truth(log_dir: Path, t_start: float, t_end: float) -> None:
    _, runs = read_truth_log(log_dir)
    tr = track_of(runs, 1)
    win = (tr.t_s >= t_start) & (tr.t_s <= t_end)
    assert win.sum() > 10, "truth log does not cover the offboard window"
    half = (tr.t_s >= t_start + 0.5 * (t_end - t_start)) & (tr.t_s <= t_end)
    assert np.mean(tr.v_ned_mps[half, 0]) == pytest.approx(OFFBOARD_SPEED_MPS, abs=0.07)
    assert abs(np.mean(tr.v_ned_mps[half, 1])) < 0.07
    moved_n = tr.pos_ned_m[win, 0][-1] - tr.pos_ned_m[win, 0][0]
    print(
        f"figure: MAVSDK offboard truth mean v_n {np.mean(tr.v_ned_mps[half, 0]):.3f} m/s, "
        f"v_e {np.mean(tr.v_ned_mps[half, 1]):+.3f} m/s, travel north {moved_n:.3f} m in "
        f"{t_end - t_start:.2f} s, alt error max "
        f"{np.max(np.abs(-tr.pos_ned_m[win, 2] - TAKEOFF_ALT_M)):.3f} m"
    )
    # 0.3 m/s for 3 s is 0.9 m; the speed-up from hover costs a little of it.
    assert 0.6 < moved_n < 1.05, moved_n
    assert np.all(np.abs(-tr.pos_ned_m[win, 2] - TAKEOFF_ALT_M) < ALT_TOLERANCE_M)
    assert tr.on_ground[-1] and not tr.armed[-1], "vehicle not landed and disarmed at the end"


# (north_m, east_m) from home; the leg lengths keep the flight short at real time.
MISSION_OFFSETS_M = ((1.5, 0.0), (1.5, 1.5), (0.0, 1.5))
MISSION_SPEED_MPS = 0.6


def test_mavsdk_mission_upload_and_fly(tmp_path: Path) -> None:
    async def run() -> tuple[list[tuple[float, float, float]], float]:
        with (
            running_sitl(tmp_path, vehicles=1, speed="1") as sitl,
            VehicleObserver(sitl.gcs_port) as obs,
        ):
            async with mavsdk_session(sitl.mavsdk_port) as s:
                await _wait_healthy_and_armable(s)
                home = await first_where(
                    s.telemetry.subscribe_home(),
                    lambda h: math.isfinite(h.latitude_deg) and h.latitude_deg != 0.0,
                    10.0,
                    "home position",
                )
                items = []
                at_home = GeodeticOrigin(home.latitude_deg, home.longitude_deg, 0.0)
                for dn, de in MISSION_OFFSETS_M:
                    lat, lon, _ = at_home.to_geodetic((dn, de, 0.0))
                    items.append(
                        MissionItem(
                            latitude_deg=lat,
                            longitude_deg=lon,
                            relative_altitude_m=TAKEOFF_ALT_M,
                            speed_m_s=MISSION_SPEED_MPS,
                            is_fly_through=False,
                            acceptance_radius_m=0.2,
                        )
                    )
                await s.mission.set_return_to_launch_after_mission(False)
                await s.mission.upload_mission(MissionPlan(items))
                downloaded = await s.mission.download_mission()
                assert len(downloaded.mission_items) == len(items)
                for up, down in zip(items, downloaded.mission_items, strict=True):
                    assert down.latitude_deg == pytest.approx(up.latitude_deg, abs=2e-7)
                    assert down.longitude_deg == pytest.approx(up.longitude_deg, abs=2e-7)
                    assert down.relative_altitude_m == pytest.approx(TAKEOFF_ALT_M, abs=0.01)

                await _arm_and_take_off(s, obs)
                t_mission = obs.vehicle_time_s
                targets = _targets_ned(obs, items)
                await _act("mission.start_mission()", s.mission.start_mission(), obs)
                await first_where(
                    s.telemetry.subscribe_flight_mode(),
                    lambda m: m == FlightMode.MISSION,
                    3.0,
                    "flight mode MISSION",
                    obs.describe,
                )
                progress = await first_where(
                    s.mission.subscribe_mission_progress(),
                    lambda p: p.total == len(items) and p.current == p.total,
                    # 3 legs of 1.5 m at 0.6 m/s with MAVSDK's 0.5 s holds: about 10 s.
                    25.0,
                    "mission progress current == total",
                    obs.describe,
                )
                assert progress.total == len(items)
                assert await s.mission.is_mission_finished()
                reached = obs.reached_seqs(t_mission)
                assert len(set(reached)) >= len(items), (reached, obs.describe())
                await _land_and_disarm(s, obs)
        return targets, t_mission

    targets, t_mission = asyncio.run(run())
    _, runs = read_truth_log(tmp_path / "sitl")
    tr = track_of(runs, 1)
    after = tr.t_s >= t_mission
    for i, target in enumerate(targets):
        dist = visited_within(tr.pos_ned_m[after], np.array(target))
        print(f"figure: MAVSDK mission waypoint {i} closest true approach {dist:.3f} m")
        assert dist <= VISIT_RADIUS_M, (
            f"waypoint {i} at {target}: closest true approach {dist:.3f} m"
        )
    assert tr.on_ground[-1] and not tr.armed[-1], "vehicle not landed and disarmed at the end"


def _targets_ned(
    obs: VehicleObserver, items: list[MissionItem]
) -> list[tuple[float, float, float]]:
    """Arena NED of lat/lon items, through the vehicle's GPS_GLOBAL_ORIGIN (with
    flightcore.geodesy, which tests/unit/test_geodesy.py checks against published figures), at
    relative altitudes above the vehicle's current home."""
    obs.wait_for("GPS_GLOBAL_ORIGIN", lambda o: o.latest("GPS_GLOBAL_ORIGIN") is not None, 5.0)
    obs.wait_for("HOME_POSITION", lambda o: o.latest("HOME_POSITION") is not None, 5.0)
    o = obs.require("GPS_GLOBAL_ORIGIN")
    origin = GeodeticOrigin(o.latitude / 1e7, o.longitude / 1e7, 0.0)
    home_d_m = float(obs.require("HOME_POSITION").z)
    out: list[tuple[float, float, float]] = []
    for it in items:
        n, e, _ = origin.to_ned(it.latitude_deg, it.longitude_deg, 0.0)
        out.append((n, e, home_d_m - float(it.relative_altitude_m)))
    return out


def test_mavsdk_param_get_set_real32(tmp_path: Path) -> None:
    async def run() -> None:
        with running_sitl(tmp_path, vehicles=1, speed="1") as sitl:
            async with mavsdk_session(sitl.mavsdk_port) as s:
                all_params = await s.param.get_all_params()
                # REAL32 only (docs/mavlink_contract.md): MAVSDK sorts what it reads into
                # float_params.
                assert all_params.float_params, "no float parameters"
                assert not all_params.int_params, [p.name for p in all_params.int_params]
                name = _pick_tunable(all_params.float_params)
                old = await s.param.get_param_float(name)
                new = old * 0.9 if old != 0.0 else 0.1
                await s.param.set_param_float(name, new)
                assert await s.param.get_param_float(name) == pytest.approx(new, rel=1e-6)
                # A fresh full read must agree (the vehicle really stored it, not MAVSDK's cache).
                again = {p.name: p.value for p in (await s.param.get_all_params()).float_params}
                assert again[name] == pytest.approx(new, rel=1e-6)
                await s.param.set_param_float(name, old)
                assert await s.param.get_param_float(name) == pytest.approx(old, rel=1e-6)

                # Out of range: the vehicle echoes the unchanged value (docs/mavlink_contract.md),
                # so MAVSDK must report failure and the value must stay.
                spec = OFFBOARD_PARAMS[0]
                before = await s.param.get_param_float(spec.name)
                with pytest.raises(ParamError):
                    await s.param.set_param_float(spec.name, spec.max * 10.0)
                assert await s.param.get_param_float(spec.name) == pytest.approx(before)

    asyncio.run(run())


def _pick_tunable(float_params: list) -> str:
    """A parameter whose value can move by 10 % and stay in range: a positive gain-like one.

    MAVSDK does not learn ranges, so prefer names that say gain (_P, _I, _D, _GAIN)."""
    gains = [p for p in float_params if p.value > 0 and p.name.endswith(("_P", "_I", "_D", "GAIN"))]
    pool = gains or [p for p in float_params if p.value > 0]
    assert pool, "no positive float parameter to try"
    return sorted(pool, key=lambda p: p.name)[0].name


QGC_WPL_FILE = Path(__file__).parent / "data" / "arena_l_then_land.waypoints"


def test_mavsdk_mission_raw_uploads_hand_written_qgc_wpl_file(tmp_path: Path) -> None:
    """MAVSDK's own QGC WPL 110 importer reads our hand-written file (home at seq 0 included) and
    the vehicle takes it: upload accepted, and the download gives the same navigation items."""

    async def run() -> None:
        with running_sitl(tmp_path, vehicles=1, speed="1") as sitl:
            async with mavsdk_session(sitl.mavsdk_port) as s:
                raw = MissionRawAsync(s.system)
                try:
                    imported = await raw.import_mission_planner_mission(str(QGC_WPL_FILE))
                    items = imported.mission_items
                    assert [it.seq for it in items] == [0, 1, 2, 3]
                    assert [it.command for it in items] == [16, 16, 16, 21]
                    await raw.upload_mission(items)
                    down = await raw.download_mission()
                finally:
                    raw.destroy()
                # The home item may or may not come back (vehicles differ); the rest must.
                nav_up = [(it.command, it.x, it.y, it.z) for it in items[1:]]
                nav_down = [(it.command, it.x, it.y, it.z) for it in down if it.frame != 0]
                assert len(nav_down) == len(nav_up), down
                for (c0, x0, y0, z0), (c1, x1, y1, z1) in zip(nav_up, nav_down, strict=True):
                    assert c1 == c0
                    assert abs(x1 - x0) <= 1 and abs(y1 - y0) <= 1  # 1e-7 deg, about 1 cm
                    assert z1 == pytest.approx(z0, abs=0.01)

    asyncio.run(run())
