"""Commander: arming, prearm refusals, mode transitions, missions, offboard entry and auto-disarm,
judged on simulated time with the point-mass stand-in (test_commander_sim.PointMassSim)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.commander import COMMANDER_PARAMS, Commander
from autopilot.commander_api import (
    RESULT_DENIED,
    LandedState,
    ManualInput,
    MissionItem,
)
from autopilot.guidance.mission import (
    DO_CHANGE_SPEED,
    DO_JUMP,
    NAV_DELAY,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
)
from autopilot.params import PARAM_NAME_MAX, ParamError, ParamRegistry
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode
from tests.unit.test_commander_sim import PointMassSim

pytestmark = pytest.mark.unit

NAN = float("nan")


def wp(seq: int, x: float, y: float, alt: float, hold_s: float = 0.0) -> MissionItem:
    return MissionItem(seq, NAV_WAYPOINT, np.array([x, y, -alt]), (hold_s, 0.0, 0.0, NAN))


def min_distance_m(sim: PointMassSim, point: np.ndarray, t0_us: int = 0) -> float:
    return min(float(np.linalg.norm(p - point)) for t, p, _, _ in sim.trace if t >= t0_us)


def test_params_are_declared_once_with_short_names() -> None:
    reg = ParamRegistry(COMMANDER_PARAMS)
    assert all(len(n) <= PARAM_NAME_MAX for n in reg)
    assert reg["NAV_ACC_RAD"] == pytest.approx(0.305)
    assert reg["COM_OF_LOSS_T"] == 1.0 and reg["COM_DL_LOSS_T"] == 10.0
    with pytest.raises(ParamError):
        Commander({"NAV_ACC_RAD": -1.0})


def test_full_flight_arm_takeoff_hold_mission_land_auto_disarm() -> None:
    sim = PointMassSim(seed=1)
    assert sim.cmd.arm(0).result == RESULT_DENIED  # no estimate yet
    sim.settle()
    st = sim.cmd.status()
    assert st.prearm_ok and st.landed is LandedState.ON_GROUND and not st.armed
    assert sim.cmd.arm(sim.t_us).accepted
    np.testing.assert_allclose(sim.cmd.status().home_ned_m, [0, 0, 0], atol=0.01)

    # Takeoff climbs at the limited rate, then holds.
    t0 = sim.t_us
    assert sim.cmd.takeoff(sim.t_us, 2.0).accepted
    assert sim.cmd.status().landed is LandedState.TAKEOFF
    first = len(sim.setpoints)
    sim.run(20.0, until=lambda: sim.cmd.mode is not FlightMode.TAKEOFF)
    assert sim.cmd.mode is FlightMode.HOLD
    assert sim.t_us - t0 >= 2.0 / 0.5 * 1e6 * 0.9  # 2 m at MPC_Z_VEL_UP 0.5 m/s, minus arrival
    _, climb = sim.setpoint_speeds_mps(first)
    assert climb.max() == pytest.approx(0.5, abs=1e-6)  # the setpoint climbs at exactly the limit
    sim.run(3.0)
    assert sim.alt_m() == pytest.approx(2.0, abs=0.05)
    assert sim.cmd.status().landed is LandedState.IN_AIR
    hold_pos = sim.pos.copy()
    sim.run(5.0)
    assert np.linalg.norm(sim.pos - hold_pos) < 0.02

    # Mission of three waypoints, each passed within the 0.305 m acceptance radius.
    points = [(3.0, 0.0, 2.0), (3.0, 3.0, 1.5), (0.0, 3.0, 1.5)]
    items = [wp(i, *p) for i, p in enumerate(points)] + [MissionItem(3, NAV_LAND, None)]
    assert sim.cmd.set_mission(items).accepted
    t_start = sim.t_us
    assert sim.cmd.mission_start(sim.t_us).accepted
    assert sim.cmd.mode is FlightMode.MISSION
    sim.run(60.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed, sim.event_texts()
    assert [seq for seq, _ in sim.reached] == [0, 1, 2, 3]
    assert sim.cmd.status().mission_current == 4  # == count: MAVLink's "mission finished"
    for x, y, alt in points:
        assert min_distance_m(sim, np.array([x, y, -alt]), t_start) <= 0.305
    # Touched down at the last waypoint's xy, and disarmed COM_DISARM_LAND (2 s) after touchdown.
    np.testing.assert_allclose(sim.pos[:2], [0.0, 3.0], atol=0.05)
    touchdown_s = sim.first_event_t_s("Touchdown")
    assert sim.first_event_t_s("Landed, disarmed") - touchdown_s == pytest.approx(2.0, abs=0.011)
    assert sim.cmd.status().landed is LandedState.ON_GROUND
    # The setpoint moves at the MPC_XY_CRUISE 1 m/s on the legs, never faster.
    horiz, _ = sim.setpoint_speeds_mps()
    assert horiz.max() == pytest.approx(1.0, abs=1e-6)


def test_prearm_refusals_say_why() -> None:
    sim = PointMassSim()
    sim.mocap_ok = False
    sim.run(1.0)
    res = sim.cmd.arm(sim.t_us)
    assert res.result == RESULT_DENIED and res.text == "PREARM: mocap stale"
    sim.mocap_ok = True
    sim.battery_v = 3.5 * sim.cells  # 3.5 V per cell < BAT_ARM_V 3.7
    sim.run(0.1)
    assert sim.cmd.arm(sim.t_us).text == f"PREARM: battery low {3.5 * sim.cells:.2f}V"
    sim.battery_v = math.nan
    sim.run(0.1)
    assert sim.cmd.arm(sim.t_us).text == "PREARM: battery not measured"
    sim.battery_v = 4.1 * sim.cells
    sim.healthy = False
    sim.run(0.1)
    assert sim.cmd.arm(sim.t_us).text == "PREARM: estimator unhealthy"
    sim.healthy = True
    sim.pos = np.array([5.8, 0.0, 0.0])  # beyond GF_RADIUS - GF_MARGIN = 5.5 m
    sim.run(0.1)
    assert sim.cmd.arm(sim.t_us).text == "PREARM: outside arena"
    assert not sim.cmd.armed
    # Forced arming skips the checks (MAVLink param2 21196).
    assert sim.cmd.arm(sim.t_us, force=True).accepted
    assert sim.cmd.disarm(sim.t_us).accepted


def test_arming_only_in_armable_modes_and_takeoff_needs_armed() -> None:
    sim = PointMassSim()
    sim.settle()
    assert sim.cmd.takeoff(sim.t_us, 1.0).text == "Takeoff refused: not armed"
    assert sim.cmd.set_mode(sim.t_us, FlightMode.LAND).result == RESULT_DENIED
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MISSION).text == "Mission refused: no mission"
    # MANUAL needs fresh sticks with the throttle low to arm.
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MANUAL).accepted
    assert sim.cmd.arm(sim.t_us).text == "PREARM: no manual input"
    sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.6, 0.0))
    sim.step()
    assert sim.cmd.arm(sim.t_us).text == "PREARM: throttle not low"
    sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.0, 0.0))
    sim.step()
    assert sim.cmd.arm(sim.t_us).accepted
    assert sim.cmd.disarm(sim.t_us).accepted
    with pytest.raises(ValueError, match="throttle"):
        sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 1.5, 0.0))
    assert sim.cmd.set_mode(sim.t_us, FlightMode.FLOCK).text == "flock mode not available"


def test_disarm_refused_in_air_unless_forced() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.0)
    res = sim.cmd.disarm(sim.t_us)
    assert res.result == RESULT_DENIED and res.text == "Disarm refused: in air"
    assert sim.cmd.armed
    assert sim.cmd.disarm(sim.t_us, force=True).accepted
    assert not sim.cmd.armed and sim.step().idle


def test_auto_disarm_without_takeoff() -> None:
    sim = PointMassSim()
    sim.settle()
    assert sim.cmd.arm(sim.t_us).accepted
    armed_s = sim.t_s
    assert sim.step().idle  # armed on the ground in HOLD: motors idle
    sim.run(15.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed
    assert sim.first_event_t_s("No takeoff, disarmed") - armed_s == pytest.approx(10.0, abs=0.011)


def test_offboard_entry_needs_a_fresh_stream_and_loss_holds() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.5)
    res = sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD)
    assert res.result == RESULT_DENIED and "no setpoint stream" in res.text
    # One setpoint is enough, as in PX4 (MAVSDK sets one, then starts), while it is fresh.
    target = Setpoint(pos_ned_m=np.array([1.0, 1.0, -1.5]))
    assert sim.cmd.offboard_setpoint(sim.t_us, target).accepted
    sim.run(0.6)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).result == RESULT_DENIED  # stale
    assert sim.cmd.offboard_setpoint(sim.t_us, target).accepted
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    sim.cmd.set_mode(sim.t_us, FlightMode.HOLD)
    # A stream at 20 Hz (the sim's rate): accepted, and flown to.
    bad = Setpoint(vel_ned_mps=np.array([np.nan, 0.0, 0.0]))
    assert sim.cmd.offboard_setpoint(sim.t_us, bad).text == "offboard velocity not finite (3,)"
    sim.offboard = target
    sim.run(0.2)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    sim.run(5.0)
    assert np.linalg.norm(sim.pos - [1.0, 1.0, -1.5]) < 0.05
    # Stream stops: HOLD after COM_OF_LOSS_T = 1.0 s from the last setpoint.
    last_sp_s = sim.t_s - (sim.t_us % 50_000) * 1e-6
    sim.offboard = None
    sim.run(3.0, until=lambda: sim.cmd.mode is FlightMode.HOLD)
    assert sim.cmd.mode is FlightMode.HOLD
    took_s = sim.t_s - last_sp_s
    assert 1.0 < took_s <= 1.0 + 0.011
    assert "Failsafe: offboard lost, holding" in sim.event_texts()
    assert sim.cmd.status().failsafe == "offboard"
    # Velocity-only offboard: the vehicle moves at the commanded velocity, keeping heading.
    sim.offboard = Setpoint(vel_ned_mps=np.array([0.0, 0.5, 0.0]))
    sim.run(0.2)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    assert sim.cmd.status().failsafe == ""
    sim.run(3.0)
    assert sim.vel[1] == pytest.approx(0.5, abs=0.02)


def test_mission_with_do_jump_loiter_time_delay_and_speed() -> None:
    sim = PointMassSim(params={"MIS_END_ACTION": 1.0})
    sim.settle()
    a, b = (2.0, 0.0, 1.5), (2.0, 2.0, 1.5)
    items = [
        MissionItem(0, NAV_TAKEOFF, np.array([0.0, 0.0, -1.5])),
        MissionItem(1, DO_CHANGE_SPEED, None, (1.0, 0.6, -1.0, 0.0)),
        wp(2, *a),
        MissionItem(3, NAV_LOITER_TIME, np.array([b[0], b[1], -b[2]]), (3.0, 0.0, 0.0, NAN)),
        MissionItem(4, DO_JUMP, None, (2.0, 2.0, 0.0, 0.0)),  # back to 2, twice
        MissionItem(5, NAV_DELAY, None, (1.5, -1.0, -1.0, -1.0)),
    ]
    assert sim.cmd.set_mission(items).accepted
    assert sim.cmd.arm(sim.t_us).accepted
    assert sim.cmd.mission_start(sim.t_us).accepted
    sim.run(120.0, until=lambda: not sim.cmd.armed)
    seqs = [s for s, _ in sim.reached]
    # Jump taken twice: items 2 and 3 flown three times, the jump reached once passed; then the
    # delay; then MIS_END_ACTION land. DO items count as reached when carried out (as PX4).
    assert seqs == [0, 1, 2, 3, 2, 3, 2, 3, 4, 5]
    times = {}
    for seq, t in sim.reached:
        times.setdefault(seq, []).append(t * 1e-6)
    # Loiter: from reaching item 3 to reaching item 2 again = 3 s + the flight back (2 m at
    # <= 0.6 m/s: at least 3.3 s).
    for t3, t2 in zip(times[3][:2], times[2][1:], strict=True):
        assert t2 - t3 >= 3.0 + 2.0 / 0.6
    # DO_CHANGE_SPEED 0.6 m/s: the setpoint never moves faster horizontally.
    horiz, _ = sim.setpoint_speeds_mps()
    assert horiz.max() == pytest.approx(0.6, abs=1e-6)
    assert "Mission complete, landing" in sim.event_texts()
    assert not sim.cmd.armed


def test_mission_validation_refuses_bad_uploads_and_keeps_the_old_one() -> None:
    cmd = Commander(ParamRegistry(COMMANDER_PARAMS))
    good = [wp(0, 1.0, 0.0, 1.0)]
    assert cmd.set_mission(good).accepted
    bad_seq = [wp(0, 1.0, 0.0, 1.0), wp(2, 1.0, 0.0, 1.0)]
    assert "seq 2" in cmd.set_mission(bad_seq).text
    loop = [
        MissionItem(0, DO_CHANGE_SPEED, None, (1, 1, 0, 0)),
        MissionItem(1, DO_JUMP, None, (0, -1, 0, 0)),
    ]
    assert "loop" in cmd.set_mission(loop).text
    nan_pos = [MissionItem(0, NAV_WAYPOINT, np.array([NAN, 0, 0]))]
    assert "finite" in cmd.set_mission(nan_pos).text
    assert "unsupported" in cmd.set_mission([MissionItem(0, 31, None)]).text
    assert cmd.status().mission_count == 1


def test_return_climbs_flies_home_and_lands() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(0.8)
    assert sim.cmd.reposition(sim.t_us, np.array([3.0, -2.0, -0.8]), None).accepted
    sim.run(15.0)
    np.testing.assert_allclose(sim.pos, [3.0, -2.0, -0.8], atol=0.05)
    assert sim.cmd.return_to_launch(sim.t_us).accepted
    t0 = sim.t_us
    sim.run(40.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed
    path = [(p, m) for t, p, m, _ in sim.trace if t >= t0]
    # Climbed to RTL_RETURN_ALT 1.5 m before moving home (within the 0.305 m acceptance).
    max_alt = max(-p[2] for p, _ in path)
    assert max_alt == pytest.approx(1.5, abs=0.05)
    first_move = next(p for p, _ in path if np.linalg.norm(p[:2] - [3.0, -2.0]) > 0.1)
    assert -first_move[2] > 1.5 - 0.305
    np.testing.assert_allclose(sim.pos[:2], [0.0, 0.0], atol=0.05)


def test_reposition_and_pause_continue_and_refusals() -> None:
    sim = PointMassSim()
    sim.settle()
    assert sim.cmd.reposition(sim.t_us, np.zeros(3), None).text == "Reposition refused: not flying"
    sim.armed_and_hovering(1.0)
    assert "outside arena" in sim.cmd.reposition(sim.t_us, np.array([8.0, 0, -1]), None).text
    assert sim.cmd.change_speed(sim.t_us, 0.0).result == RESULT_DENIED
    items = [wp(0, 4.0, 0.0, 1.0), wp(1, 0.0, 0.0, 1.0)]
    assert sim.cmd.set_mission(items).accepted
    assert sim.cmd.mission_start(sim.t_us).accepted
    sim.run(2.0)
    assert sim.cmd.pause_continue(sim.t_us, True).accepted
    assert sim.cmd.mode is FlightMode.HOLD
    sim.run(3.0)
    paused_at = sim.pos.copy()
    sim.run(3.0)
    assert np.linalg.norm(sim.pos - paused_at) < 0.02
    assert sim.cmd.pause_continue(sim.t_us, False).accepted
    assert sim.cmd.mode is FlightMode.MISSION
    sim.run(30.0, until=lambda: [s for s, _ in sim.reached] == [0, 1])
    assert [s for s, _ in sim.reached] == [0, 1]


def test_condition_yaw_turns_at_the_limited_rate() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.0)
    assert sim.cmd.condition_yaw(sim.t_us, math.pi / 2, relative=False).accepted
    yaws = []
    for _ in range(300):
        yaws.append(sim.step().yaw_rad)
    rates = np.diff(yaws) / 0.01
    assert max(rates) == pytest.approx(math.radians(45.0), rel=1e-6)  # MPC_YAWRAUTO_MAX
    assert yaws[-1] == pytest.approx(math.pi / 2)


def test_posctl_holds_without_sticks_and_flies_with_them() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.0)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.POSCTL).accepted
    start = sim.pos.copy()
    sim.run(3.0)  # no sticks at all: hold
    assert np.linalg.norm(sim.pos - start) < 0.03
    for _ in range(300):  # full forward stick for 3 s, heading north
        sim.cmd.manual_input(ManualInput(sim.t_us, 1.0, 0.0, 0.5, 0.0))
        sim.step()
    assert sim.vel[0] == pytest.approx(1.0, abs=0.05)  # MPC_VEL_MANUAL
    for _ in range(300):
        sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.5, 0.0))
        sim.step()
    assert abs(sim.vel[0]) < 0.02 and sim.alt_m() == pytest.approx(1.0, abs=0.05)


def test_manual_mode_maps_sticks_to_attitude_thrust_and_yaw_rate() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.0)
    sim.cmd.manual_input(ManualInput(sim.t_us, 0.5, -1.0, 0.55, 1.0))
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MANUAL).accepted
    sp = sim.step()
    dz = 0.1
    assert sp.roll_rad == pytest.approx(-math.radians(15.0))
    assert sp.pitch_rad == pytest.approx(-math.radians(15.0) * (0.5 - dz) / (1 - dz))
    assert sp.thrust_frac == pytest.approx(0.55)
    assert sp.yaw_rate_radps == pytest.approx(math.radians(90.0)) and sp.yaw_rad is None


def test_mission_return_item_lands_at_home_and_is_reached_at_touchdown() -> None:
    sim = PointMassSim(seed=4)
    sim.settle()
    items = [wp(0, 2.0, 2.0, 1.0), MissionItem(1, NAV_RETURN_TO_LAUNCH, None)]
    assert sim.cmd.set_mission(items).accepted
    assert sim.cmd.arm(sim.t_us).accepted
    assert sim.cmd.mission_start(sim.t_us).accepted  # from the ground: implicit takeoff first
    sim.run(60.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed
    assert [s for s, _ in sim.reached] == [0, 1]
    assert sim.reached[1][1] * 1e-6 == pytest.approx(sim.first_event_t_s("Touchdown"), abs=0.011)
    np.testing.assert_allclose(sim.pos, [0.0, 0.0, 0.0], atol=0.05)
    # The return climbed to RTL_RETURN_ALT (1.5 m) from the 1 m waypoint before flying home.
    assert max(-p[2] for _, p, _, _ in sim.trace) == pytest.approx(1.5, abs=0.05)


def test_mission_heading_keeps_by_default_faces_the_leg_when_asked_and_obeys_param4() -> None:
    def fly(params: dict[str, float], items: list[MissionItem]) -> PointMassSim:
        sim = PointMassSim(params=params)
        sim.armed_and_hovering(1.0)
        assert sim.cmd.set_mission(items).accepted
        assert sim.cmd.mission_start(sim.t_us).accepted
        sim.run(20.0, until=lambda: len(sim.reached) == len(items))
        sim.run(5.0)  # a half turn at MPC_YAWRAUTO_MAX 45 deg/s takes 4 s
        return sim

    east = [wp(0, 0.0, 3.0, 1.0)]
    keep = fly({}, east)
    assert all(sp.yaw_rad == pytest.approx(0.0, abs=1e-9) for sp in keep.setpoints[-500:])
    face = fly({"MIS_YAW_MODE": 1.0}, east)
    # The leg starts at the hold point, a few millimetres off the origin (seeded nav noise): over
    # 3 m that turns the leg by well under 2 mrad.
    assert face.setpoints[-1].yaw_rad == pytest.approx(math.pi / 2, abs=2e-3)
    south = [MissionItem(0, NAV_WAYPOINT, np.array([1.0, 0.0, -1.0]), (0.0, 0.0, 0.0, 180.0))]
    assert abs(fly({"MIS_YAW_MODE": 1.0}, south).setpoints[-1].yaw_rad) == pytest.approx(math.pi)


def test_home_speed_yaw_and_mission_current_commands() -> None:
    sim = PointMassSim()
    sim.settle()
    assert (
        sim.cmd.set_home(sim.t_us, np.array([9.0, 0.0, 0.0])).text == "Home refused: outside arena"
    )
    assert sim.cmd.set_home(sim.t_us, np.array([1.0, 1.0, 0.0])).accepted
    assert sim.cmd.arm(sim.t_us).accepted
    np.testing.assert_allclose(sim.cmd.status().home_ned_m, [1.0, 1.0, 0.0])  # kept at arming
    assert sim.cmd.condition_yaw(sim.t_us, 0.5, relative=True).accepted  # HOLD is an auto mode
    items = [wp(0, 3.0, 0.0, 1.0), wp(1, 3.0, 3.0, 1.0), wp(2, 0.0, 3.0, 1.0)]
    assert sim.cmd.set_mission(items).accepted
    assert sim.cmd.set_mission_current(sim.t_us, 5).result == RESULT_DENIED
    assert sim.cmd.set_mission_current(sim.t_us, 1).accepted
    assert sim.cmd.mission_start(sim.t_us, 1).accepted
    assert sim.cmd.status().mission_current == 1
    sim.run(4.0)
    assert sim.cmd.change_speed(sim.t_us, 0.4).accepted  # mid-leg
    start = len(sim.setpoints)
    sim.run(30.0, until=lambda: [s for s, _ in sim.reached] == [1, 2])
    assert [s for s, _ in sim.reached] == [1, 2]  # started at item 1
    horiz, _ = sim.setpoint_speeds_mps(start + 100)  # after the slow-down from 1 m/s
    assert horiz.max() == pytest.approx(0.4, abs=1e-6)
    assert sim.cmd.condition_yaw(sim.t_us, math.inf, relative=False).result == RESULT_DENIED


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_command_storms_never_raise_or_leave_a_bad_state(seed: int) -> None:
    """Seeded random commands, sticks, offboard setpoints and sensor faults at random times: the
    commander never raises (except the documented ValueError for bad sticks), every command
    answers with a MAV_RESULT, event texts fit a STATUSTEXT and disarmed means idle."""
    rng = np.random.default_rng(seed)
    sim = PointMassSim(seed=seed)
    sim.settle()
    cmd = sim.cmd
    modes = list(FlightMode)
    items = [wp(0, 2.0, 0.0, 1.0), MissionItem(1, DO_JUMP, None, (0.0, 1.0, 0.0, 0.0)),
             wp(2, 0.0, 2.0, 1.5, hold_s=1.0), MissionItem(3, NAV_LAND, None)]  # fmt: skip
    for _ in range(3000):
        r = rng.random()
        t = sim.t_us
        if r < 0.01:
            res = cmd.arm(t, force=bool(rng.random() < 0.2))
        elif r < 0.015:
            res = cmd.disarm(t, force=bool(rng.random() < 0.1))
        elif r < 0.03:
            res = cmd.set_mode(t, modes[rng.integers(len(modes))])
        elif r < 0.035:
            res = cmd.takeoff(t, float(rng.uniform(-1.0, 7.0)))
        elif r < 0.04:
            res = cmd.set_mission(items)
        elif r < 0.045:
            res = cmd.mission_start(t, int(rng.integers(-1, 5)))
        elif r < 0.05:
            res = cmd.reposition(t, rng.uniform(-7, 7, 3) * [1, 1, 0.3], None)
        elif r < 0.055:
            res = cmd.pause_continue(t, bool(rng.random() < 0.5))
        elif r < 0.06:
            res = cmd.change_speed(t, float(rng.uniform(-1.0, 3.0)))
        elif r < 0.065:
            res = cmd.condition_yaw(t, float(rng.uniform(-4, 4)), bool(rng.random() < 0.5))
        elif r < 0.07:
            res = cmd.land(t)
        elif r < 0.075:
            res = cmd.return_to_launch(t)
        elif r < 0.08:
            res = cmd.set_mission_current(t, int(rng.integers(-1, 5)))
        elif r < 0.1:
            res = cmd.offboard_setpoint(t, Setpoint(vel_ned_mps=rng.uniform(-0.5, 0.5, 3)))
        elif r < 0.12:
            sticks = ManualInput(t, *rng.uniform(-1, 1, 2), float(rng.uniform(0, 1)), 0.0)
            cmd.manual_input(sticks)
            res = None
        elif r < 0.125:
            sim.mocap_ok = not sim.mocap_ok
            res = None
        elif r < 0.127:
            sim.healthy = not sim.healthy
            res = None
        elif r < 0.128:
            res = cmd.terminate(t) if rng.random() < 0.2 else None
        else:
            res = None
        if res is not None:
            assert res.result in (0, 1, 2, 3, 4, 5) and len(res.text) <= 50
        sp = sim.step()
        if not cmd.armed:
            assert sp.idle
        if sp.pos_ned_m is not None and not sp.idle:
            assert np.asarray(sp.pos_ned_m).shape == (3,)
    assert all(len(e.text) <= 50 for e in sim.events)
    assert np.all(np.isfinite(sim.pos))
