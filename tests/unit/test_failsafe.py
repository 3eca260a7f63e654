"""Failsafes: each one triggered on the point-mass stand-in, the time from trigger to action
measured on simulated time, and their precedence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.commander_api import RESULT_DENIED, ManualInput, MissionItem, Severity
from autopilot.failsafe import (
    FAILSAFE_PARAMS,
    PRECEDENCE,
    FailsafeAction,
    FailsafeConfig,
    FailsafeInputs,
    FailsafeMonitor,
    tilt_rad,
)
from autopilot.guidance.mission import NAV_LOITER_UNLIM
from autopilot.nav_state import EstimatorHealth, NavState
from autopilot.setpoint import Setpoint
from flightcore.modes import FlightMode
from flightcore.rotation import quat_from_euler
from tests.unit.test_commander_sim import DT_US, PointMassSim

pytestmark = pytest.mark.unit

STEP_S = DT_US * 1e-6


def loiter_in_mission(sim: PointMassSim, x: float = 1.0, y: float = 1.0, alt: float = 1.5) -> None:
    items = [MissionItem(0, NAV_LOITER_UNLIM, np.array([x, y, -alt]))]
    assert sim.cmd.set_mission(items).accepted
    assert sim.cmd.mission_start(sim.t_us).accepted
    sim.run(8.0)
    assert sim.cmd.mode is FlightMode.MISSION


def test_gcs_link_loss_holds_after_10_s_then_lands_only_once_a_gcs_was_seen() -> None:
    quiet = PointMassSim()
    quiet.armed_and_hovering()
    quiet.run(15.0)  # never a heartbeat: no link-loss failsafe
    assert quiet.cmd.status().failsafe == "" and quiet.cmd.mode is FlightMode.HOLD

    sim = PointMassSim()
    sim.gcs_alive = True
    sim.armed_and_hovering()
    loiter_in_mission(sim)
    sim.run(1.0, until=lambda: sim.t_us % 1_000_000 == 0)
    last_hb_s = sim.t_s
    sim.gcs_alive = False
    sim.run(12.0, until=lambda: sim.cmd.mode is FlightMode.HOLD)
    hold_s = sim.t_s - last_hb_s
    assert 10.0 < hold_s <= 10.0 + STEP_S + 1e-9
    assert sim.cmd.status().failsafe == "gcs_link"
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MISSION).result == RESULT_DENIED
    sim.run(25.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    land_s = sim.t_s - last_hb_s
    assert 30.0 < land_s <= 30.0 + STEP_S + 1e-9  # COM_DL_LOSS_T + COM_DL_LAND_T
    sim.run(20.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed and sim.alt_m() == 0.0
    texts = sim.event_texts()
    assert "Failsafe: GCS link lost, holding" in texts
    assert "Failsafe: GCS link lost, landing" in texts


def test_heartbeat_back_clears_link_loss_and_user_regains_control() -> None:
    sim = PointMassSim()
    sim.gcs_alive = True
    sim.armed_and_hovering()
    sim.gcs_alive = False
    sim.run(12.0)
    assert sim.cmd.status().failsafe == "gcs_link"
    sim.cmd.gcs_heartbeat(sim.t_us)
    sim.step()
    assert sim.cmd.set_mode(sim.t_us, FlightMode.POSCTL).accepted
    assert sim.cmd.status().failsafe == ""


def test_mocap_loss_holds_after_half_a_second_and_lands_after_five() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    loiter_in_mission(sim)
    last_fix_s = sim.t_s
    sim.mocap_ok = False
    sim.run(2.0, until=lambda: sim.cmd.mode is FlightMode.HOLD)
    assert 0.5 < sim.t_s - last_fix_s <= 0.5 + STEP_S + 1e-9
    assert sim.cmd.status().failsafe == "mocap"
    hold_at = sim.pos.copy()
    sim.run(6.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    assert 5.0 < sim.t_s - last_fix_s <= 5.0 + STEP_S + 1e-9
    assert np.linalg.norm(sim.pos - hold_at) < 0.05  # it held where it was
    sim.run(20.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed


def test_mocap_loss_that_makes_the_estimator_unhealthy_is_still_the_mocap_failsafe() -> None:
    """The flight estimator marks itself unhealthy when mocap goes stale: that must not cut the
    mocap hold short with the estimator's blind landing."""
    sim = PointMassSim()
    sim.armed_and_hovering()
    last_fix_s = sim.t_s
    sim.mocap_ok = False
    sim.healthy = False
    sim.run(4.0)
    assert sim.cmd.mode is FlightMode.HOLD and sim.cmd.status().failsafe == "mocap"
    sim.run(2.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    assert 5.0 < sim.t_s - last_fix_s <= 5.0 + STEP_S + 1e-9
    assert sim.cmd.status().failsafe == "mocap"
    assert math.isfinite(sim.step().pos_ned_m[0])  # a position-held landing, not the blind one


def test_low_battery_returns_then_critical_lands() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    assert sim.cmd.reposition(sim.t_us, np.array([3.0, 0.0, -1.5]), None).accepted
    sim.run(8.0)
    sim.battery_v = sim.cells * 3.55  # below BAT_LOW_V 3.6 per cell
    low_s = sim.t_s + STEP_S
    sim.run(5.0, until=lambda: sim.cmd.mode is FlightMode.RETURN)
    assert sim.t_s - low_s == pytest.approx(2.0, abs=1e-6)  # BAT_FS_T
    assert sim.cmd.status().failsafe == "battery"
    # The pack recovers a little under less load: the return goes on (latched).
    sim.battery_v = sim.cells * 3.65
    sim.run(2.0)
    assert sim.cmd.mode is FlightMode.RETURN
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MISSION).result == RESULT_DENIED
    sim.battery_v = sim.cells * 3.3  # below BAT_CRIT_V 3.4
    crit_s = sim.t_s + STEP_S
    sim.run(5.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    assert sim.t_s - crit_s == pytest.approx(2.0, abs=1e-6)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.RETURN).result == RESULT_DENIED
    sim.run(20.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed
    critical = [e for e in sim.events if "battery critical" in e.text]
    assert critical and critical[0].severity is Severity.CRITICAL


def test_geofence_breach_stops_and_returns_inside() -> None:
    """Flown setpoints stop short of the breach line (tests/unit/test_fence.py); something
    else (a gust, a push) takes the vehicle over it here: the failsafe acts on the first step."""
    sim = PointMassSim()
    sim.armed_and_hovering()
    assert sim.cmd.reposition(sim.t_us, np.array([0.0, 3.0, -1.5]), None).accepted
    sim.run(8.0)
    start = len(sim.trace)
    sim.pos = np.array([0.0, 5.51, -1.5])
    sim.vel = np.array([0.0, 1.0, 0.0])
    sim.run(1.0, until=lambda: sim.cmd.status().failsafe == "geofence")
    assert sim.cmd.mode is FlightMode.HOLD and len(sim.trace) - start <= 2
    sim.run(8.0)
    radii = [math.hypot(p[0], p[1]) for _, p, _, _ in sim.trace[start:]]
    assert max(radii) < 6.0  # never reached the wall
    assert math.hypot(sim.pos[0], sim.pos[1]) == pytest.approx(6.0 - 2 * 0.5, abs=0.05)
    assert sim.cmd.status().failsafe == "geofence"  # shown until the user picks a mode
    assert sim.cmd.set_mode(sim.t_us, FlightMode.POSCTL).accepted


def test_estimator_unhealthy_lands_on_velocity_alone() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    sim.healthy = False
    bad_s = sim.t_s + STEP_S
    sim.run(3.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    assert sim.t_s - bad_s == pytest.approx(1.0, abs=1e-6)  # COM_EKF_T
    sp = sim.step()
    assert math.isnan(sp.pos_ned_m[0]) and math.isnan(sp.pos_ned_m[1])
    assert sp.vel_ned_mps[0] == 0.0 and sp.vel_ned_mps[1] == 0.0
    sim.run(20.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed and sim.alt_m() == 0.0


def test_tilt_beyond_60_deg_for_0_2_s_terminates_and_a_blip_does_not() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    sim.tilt_rad = math.radians(70.0)
    sim.run(0.15)
    sim.tilt_rad = 0.0
    sim.run(1.0)
    assert sim.cmd.armed and sim.cmd.status().failsafe == ""
    sim.tilt_rad = math.radians(70.0)
    tilt_s = sim.t_s + STEP_S
    sim.run(1.0, until=lambda: not sim.cmd.armed)
    assert sim.t_s - tilt_s == pytest.approx(0.2, abs=1e-6)  # COM_TILT_T
    st = sim.cmd.status()
    assert st.terminated and st.failsafe == "crash" and sim.setpoint.idle
    assert "Failsafe: crash (tilt), motors off" in sim.event_texts()


def test_flight_termination_command_cuts_motors_now_and_latches() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    assert sim.cmd.terminate(sim.t_us).accepted
    assert not sim.cmd.armed
    assert sim.step().idle
    st = sim.cmd.status()
    assert st.terminated and st.failsafe == "terminate"
    sim.run(3.0)  # falls to the floor
    assert sim.cmd.arm(sim.t_us).text == "PREARM: flight terminated"
    assert sim.cmd.arm(sim.t_us, force=True).accepted
    assert not sim.cmd.status().terminated


def test_offboard_loss_lands_when_configured() -> None:
    sim = PointMassSim(params={"COM_OBL_ACT": 1.0})
    sim.armed_and_hovering()
    sim.offboard = Setpoint(pos_ned_m=np.array([0.0, 0.0, -1.5]))
    sim.run(0.2)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.OFFBOARD).accepted
    sim.run(1.0)
    sim.offboard = None
    last_sp_s = sim.t_s - (sim.t_us % 50_000) * 1e-6
    sim.run(3.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    assert 1.0 < sim.t_s - last_sp_s <= 1.0 + STEP_S + 1e-9
    assert "Failsafe: offboard lost, landing" in sim.event_texts()


def test_manual_stick_loss_holds() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.5, 0.0))
    assert sim.cmd.set_mode(sim.t_us, FlightMode.STABILIZED).accepted
    last_s = sim.t_s
    sim.run(2.0, until=lambda: sim.cmd.mode is FlightMode.HOLD)
    assert 0.5 < sim.t_s - last_s <= 0.5 + STEP_S + 1e-9  # COM_RC_LOSS_T


def test_precedence_mocap_over_battery_and_handover_when_it_clears() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    loiter_in_mission(sim)
    sim.mocap_ok = False
    sim.battery_v = sim.cells * 3.5
    sim.run(3.0)
    st = sim.cmd.status()
    assert st.failsafe == "mocap" and sim.cmd.mode is FlightMode.HOLD
    assert "battery failsafe under mocap" in sim.event_texts()
    sim.mocap_ok = True
    back_s = sim.t_s + STEP_S
    sim.run(1.0, until=lambda: sim.cmd.mode is FlightMode.RETURN)
    assert sim.cmd.mode is FlightMode.RETURN and sim.cmd.status().failsafe == "battery"
    assert sim.t_s - back_s <= STEP_S + 1e-9  # the battery return follows at once


def _nav(t_us: int, **health: object) -> NavState:
    return NavState(
        t_us=t_us,
        pos_ned_m=np.array([9.0, 0.0, -1.0]),  # outside the fence
        vel_ned_mps=np.array([0.0, 0.0, np.nan]) if health.get("healthy") is False else np.zeros(3),
        q_ned_frd=quat_from_euler(math.radians(80.0), 0.0, 0.0),
        euler_rad=np.array([math.radians(80.0), 0.0, 0.0]),
        omega_frd_radps=np.zeros(3),
        health=EstimatorHealth(**health),  # type: ignore[arg-type]
    )


def test_every_failsafe_at_once_is_ordered_by_the_documented_precedence() -> None:
    mon = FailsafeMonitor()
    cfg = FailsafeConfig.from_params(FAILSAFE_PARAMS.defaults())
    active = []
    # 3 s with everything wrong (the estimate non-finite, so the estimator failsafe holds even
    # with mocap stale)
    for k in range(0, 3_000_001, 10_000):
        inp = FailsafeInputs(
            t_us=20_000_000 + k,
            armed=True,
            mode=FlightMode.OFFBOARD,
            nav=_nav(20_000_000 + k, healthy=False, mocap_age_s=1.0 + k * 1e-6),
            battery_voltage_v=cfg.n_cells * 3.0,  # below BAT_CRIT_V per cell
            gcs_last_t_us=0,
            offboard_age_s=5.0,
            manual_age_s=math.inf,
            terminate_requested=True,
        )
        active = mon.update(inp, cfg)
    names = [a.name for a in active]
    assert names == [n for n in PRECEDENCE if n != "manual"]
    assert active[0].action is FailsafeAction.TERMINATE
    assert {a.name: a.action for a in active}["battery"] is FailsafeAction.LAND
    assert all(len(a.text) <= 50 for a in active)
    assert active[names.index("geofence")].target_ned_m is not None
    assert tilt_rad(quat_from_euler(0.3, -0.4, 2.0)) == pytest.approx(
        math.acos(math.cos(0.3) * math.cos(0.4))
    )
    # Disarmed: nothing but a requested termination.
    idle = FailsafeInputs(0, False, FlightMode.HOLD, _nav(0), 9.0, 0, 9.0, 9.0, False)
    assert mon.update(idle, cfg) == []


def test_a_failsafe_does_not_undo_a_safer_mode() -> None:
    """Low battery while already landing: keep landing (no climb for a return)."""
    sim = PointMassSim()
    sim.armed_and_hovering(2.5)
    assert sim.cmd.land(sim.t_us).accepted
    sim.run(1.0)
    sim.battery_v = sim.cells * 3.55
    sim.run(3.0)
    assert sim.cmd.mode is FlightMode.LAND and sim.cmd.status().failsafe == "battery"
    assert "Failsafe: battery low, continuing LAND" in sim.event_texts()
    sim.run(20.0, until=lambda: not sim.cmd.armed)
    assert not sim.cmd.armed
    alts = [-p[2] for t, p, _, _ in sim.trace]
    assert max(alts[-2000:]) <= 2.5 + 0.05  # never climbed back


def test_offboard_stream_may_not_stop_the_motors() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering()
    res = sim.cmd.offboard_setpoint(sim.t_us, Setpoint(idle=True))
    assert res.result == RESULT_DENIED and res.text == "offboard idle refused"


def test_precedence_geofence_over_link_loss() -> None:
    """Link lost (hold) while drifting out of the fence: the fence recovery wins and the vehicle
    is brought back inside; the link loss waits underneath."""
    sim = PointMassSim()
    sim.gcs_alive = True
    sim.armed_and_hovering()
    assert sim.cmd.reposition(sim.t_us, np.array([0.0, 4.5, -1.5]), None).accepted
    sim.run(10.0)
    sim.gcs_alive = False
    sim.run(11.0, until=lambda: sim.cmd.status().failsafe == "gcs_link")
    assert sim.cmd.status().failsafe == "gcs_link"
    sim.pos[1] = 5.7  # a gust carries it past the breach line
    sim.step()
    assert sim.cmd.status().failsafe == "geofence"  # outranks the link loss at once
    sim.run(6.0)
    assert "Failsafe: geofence breach, back inside" in sim.event_texts()
    assert math.hypot(sim.pos[0], sim.pos[1]) == pytest.approx(5.0, abs=0.05)
    # Back inside, the link loss (still on) is the failsafe in effect again; it keeps the hold.
    assert sim.cmd.status().failsafe == "gcs_link" and sim.cmd.mode is FlightMode.HOLD


def test_a_non_finite_estimate_never_raises_and_lands_blind() -> None:
    """The estimator blows up mid-mission: the loop keeps running, commands needing a position
    are refused with a reason, and the estimator failsafe lands on velocity alone."""
    sim = PointMassSim()
    sim.armed_and_hovering()
    loiter_in_mission(sim)
    real_nav = sim.nav

    def broken_nav() -> NavState:
        nav = real_nav()
        return NavState(
            t_us=nav.t_us,
            pos_ned_m=np.full(3, np.nan),
            vel_ned_mps=nav.vel_ned_mps,
            q_ned_frd=nav.q_ned_frd,
            euler_rad=nav.euler_rad,
            omega_frd_radps=nav.omega_frd_radps,
            health=EstimatorHealth(converged=False, healthy=False, mocap_age_s=0.01),
        )

    sim.nav = broken_nav  # type: ignore[method-assign]
    bad_s = sim.t_s + STEP_S
    sim.run(0.5)
    assert sim.cmd.takeoff(sim.t_us, 2.0).text == "Takeoff refused: no position estimate"
    assert sim.cmd.reposition(sim.t_us, np.zeros(3), None).text.endswith("no position estimate")
    assert sim.cmd.set_mode(sim.t_us, FlightMode.POSCTL).text.endswith("no position estimate")
    sim.run(2.0, until=lambda: sim.cmd.mode is FlightMode.LAND)
    assert sim.t_s - bad_s == pytest.approx(1.0, abs=1e-6)
    assert sim.cmd.status().failsafe == "estimator"
    sim.run(1.0)
    sp = sim.step()
    # No height either: descending on vertical speed alone, at MPC_LAND_SPEED once ramped up.
    assert np.all(np.isnan(sp.pos_ned_m)) and sp.vel_ned_mps[2] == pytest.approx(0.3)


def test_stick_flight_keeps_the_pilot_in_charge_when_mocap_goes() -> None:
    """In MANUAL (the data-collection mode) the sticks fly attitude and thrust: a mocap loss or
    an unhealthy estimate is no reason to take the vehicle away, but position modes are refused
    until mocap is back."""
    sim = PointMassSim()
    sim.armed_and_hovering()
    sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.5, 0.0))
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MANUAL).accepted
    sim.mocap_ok = False
    sim.healthy = False
    for _ in range(600):  # 6 s of sticks
        sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.5, 0.0))
        sim.step()
    assert sim.cmd.mode is FlightMode.MANUAL and sim.cmd.status().failsafe == ""
    assert sim.cmd.set_mode(sim.t_us, FlightMode.POSCTL).text == "POSCTL refused: mocap stale"
    assert sim.cmd.takeoff(sim.t_us, 2.0).text == "Takeoff refused: mocap stale"
    assert sim.cmd.land(sim.t_us).accepted  # landing is always allowed


def test_an_estimate_that_stops_advancing_is_stale_in_every_mode() -> None:
    """With the loop's clock given to step() (the HAL frame time), an estimator that stops
    (no IMU samples) is caught: arming refused, and in flight the estimator failsafe after
    COM_EKF_T, even in MANUAL."""
    sim = PointMassSim()
    sim.settle()
    frozen = sim.nav()
    assert sim.cmd.step(frozen, sim.battery_v, t_us=frozen.t_us + 200_000).idle
    assert sim.cmd.arm(frozen.t_us + 200_000).text == "PREARM: estimate stale"

    sim = PointMassSim()
    sim.armed_and_hovering()
    sim.cmd.manual_input(ManualInput(sim.t_us, 0.0, 0.0, 0.5, 0.0))
    assert sim.cmd.set_mode(sim.t_us, FlightMode.MANUAL).accepted
    frozen = sim.nav()
    t = sim.t_us
    for k in range(1, 200):
        sim.cmd.manual_input(ManualInput(t + k * 10_000, 0.0, 0.0, 0.5, 0.0))
        sim.cmd.step(frozen, sim.battery_v, t_us=t + k * 10_000)
        if sim.cmd.mode is FlightMode.LAND:
            break
    assert sim.cmd.status().failsafe == "estimator"
    # Stale once older than NAV_STALE_S (0.1 s), then COM_EKF_T (1 s) of persistence.
    assert k * 0.01 == pytest.approx(0.1 + 0.01 + 1.0, abs=1e-6)
