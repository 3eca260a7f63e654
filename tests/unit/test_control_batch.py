"""The batch form of the flight control: N rows at once equal N vehicles stepped one by one (one
runs the kernels on Python floats, the other on numpy columns), per-row gains, per-row resets,
and a refused batch changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import (
    CASCADED_PID_PARAMS,
    CONTROL_PARAMS,
    CascadedPid,
    ControlChain,
    ControlDemand,
    Controller,
    DemandBatch,
    NavBatch,
    SetpointBatch,
    XCellMixer,
    baseline_control,
    make_mixer,
)
from autopilot.control.mixers import MIXER_PARAMS, airframe
from autopilot.nav_state import NavState
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from flightcore.rotation import quat_from_euler, quat_to_euler

pytestmark = pytest.mark.unit

N = 7
STEPS = 400
DT_S = 0.01


def nav_at(k: int, i: int) -> NavState:
    """A smooth, different attitude and random motion per row (open loop: no plant needed)."""
    rng = np.random.default_rng(1000 * k + i)
    t = k * DT_S
    euler = np.array(
        [0.2 * math.sin(0.7 * t + i), 0.15 * math.cos(0.5 * t + i), 3.0 * math.sin(0.1 * t + i)]
    )
    q = quat_from_euler(*euler)
    return NavState(
        int(t * 1e6),
        rng.standard_normal(3),
        0.5 * rng.standard_normal(3),
        q,
        quat_to_euler(q),
        0.5 * rng.standard_normal(3),
    )


def setpoint_at(k: int, i: int) -> Setpoint:
    """Every kind of setpoint the commander gives, changing every second, differently per row."""
    kind = (k // 100 + i) % 7
    goal = np.array([1.0, -2.0, -1.5 - 0.1 * i])
    if kind == 0:
        return Setpoint(pos_ned_m=goal, yaw_rad=0.5)
    if kind == 1:
        return Setpoint(vel_ned_mps=np.array([0.5, -0.3, 0.2]), yaw_rate_radps=0.3)
    if kind == 2:
        return Setpoint(roll_rad=0.1, pitch_rad=-0.2, thrust_frac=0.6, yaw_rate_radps=0.5)
    if kind == 3:
        return Setpoint(
            pos_ned_m=np.array([math.nan, math.nan, -1.5]),
            vel_ned_mps=np.array([math.nan, math.nan, 0.0]),
            roll_rad=0.05,
            pitch_rad=0.0,
            yaw_rad=1.0,
        )
    if kind == 4:
        return Setpoint(idle=True) if k % 100 < 20 else Setpoint(pos_ned_m=goal)
    if kind == 5:
        return Setpoint(vel_ned_mps=np.array([3.0, 3.0, -3.0]), yaw_rad=-3.0)  # saturating
    return Setpoint(pos_ned_m=goal * 5.0, accel_ned_mps2=np.array([0.5, 0.2, -0.1]))


def fly_rows(batch: ControlChain, singles: list[ControlChain]) -> tuple[np.ndarray, np.ndarray]:
    """Step the batch and the single chains on the same inputs; their commands (STEPS, N, 4)."""
    out_batch = np.empty((STEPS, len(singles), 4))
    out_single = np.empty_like(out_batch)
    for k in range(STEPS):
        navs = [nav_at(k, i) for i in range(len(singles))]
        sps = [setpoint_at(k, i) for i in range(len(singles))]
        mixed = batch.update_batch(SetpointBatch.of(sps), NavBatch.of(navs), DT_S)
        out_batch[k] = np.stack(
            (mixed.motor_upper, mixed.motor_lower, mixed.servo_roll, mixed.servo_pitch), axis=1
        )
        for i, chain in enumerate(singles):
            a = chain.update(sps[i], navs[i], DT_S)
            assert a.t_us == navs[i].t_us and a.armed
            out_single[k, i] = (a.motor_upper, a.motor_lower, a.servo_roll, a.servo_pitch)
    return out_batch, out_single


def test_a_batch_flies_as_its_rows_would_one_by_one() -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    batch, singles = baseline_control(registry, N), [baseline_control(registry) for _ in range(N)]
    out_batch, out_single = fly_rows(batch, singles)
    # The same arithmetic in the same order; only the libraries' transcendental functions may
    # differ in the last bit.
    np.testing.assert_allclose(out_batch, out_single, rtol=0.0, atol=1e-12)
    assert np.ptp(out_batch[-1], axis=0).min() > 1e-3  # the rows really flew differently


def test_candidate_gains_per_row() -> None:
    """N candidate tunings in one CascadedPid: row i is the controller of tuning i."""
    tunings = []
    for i in range(N):
        r = ParamRegistry(CONTROL_PARAMS)
        r.set("MPC_XY_VEL_P", 2.0 + 0.5 * i)
        r.set("MC_ROLLRATE_P", 0.6 + 0.1 * i)
        r.set("MC_YAW_P", 1.0 + 0.4 * i)
        tunings.append(r)
    batch = ControlChain(CascadedPid(tunings), make_mixer(tunings[0], N))
    assert batch.n == N
    singles = [baseline_control(r) for r in tunings]
    out_batch, out_single = fly_rows(batch, singles)
    np.testing.assert_allclose(out_batch, out_single, rtol=0.0, atol=1e-12)


def test_reset_of_some_rows_only() -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    chain = baseline_control(registry, 3)
    sps = SetpointBatch.of([Setpoint(pos_ned_m=np.array([1.0, 0.0, -1.5]), yaw_rad=0.0)] * 3)
    for k in range(50):
        navs = NavBatch.of([nav_at(k, 0)] * 3)
        chain.update_batch(sps, navs, DT_S)
    chain.reset(np.array([False, True, False]))
    fresh = baseline_control(registry, 3)
    fresh.reset()
    navs = NavBatch.of([nav_at(50, 0)] * 3)
    a, b = chain.update_batch(sps, navs, DT_S), fresh.update_batch(sps, navs, DT_S)
    assert a.frame(1) == b.frame(1)  # the reset row answers as a controller just armed
    assert a.frame(0) == a.frame(2) != b.frame(0)  # the others kept their integrators


def test_a_refused_batch_changes_nothing() -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    chain, twin = baseline_control(registry, 3), baseline_control(registry, 3)
    sps = SetpointBatch.of([Setpoint(pos_ned_m=np.array([1.0, 0.0, -1.5]))] * 3)
    good = [nav_at(0, i) for i in range(3)]
    bad = list(good)
    bad[1] = NavState(0, good[1].pos_ned_m, np.array([0.0, math.nan, 0.0]), good[1].q_ned_frd,
                      good[1].euler_rad, good[1].omega_frd_radps)  # fmt: skip
    with pytest.raises(ValueError, match="vel_ned_mps"):
        chain.update_batch(sps, NavBatch.of(bad), DT_S)
    with pytest.raises(ValueError, match="dt_s"):
        chain.update_batch(sps, NavBatch.of(good), np.array([0.01, 0.0, 0.01]))
    # An idle row's estimate may be anything.
    flying = Setpoint(pos_ned_m=np.zeros(3))
    idle = SetpointBatch.of([flying, Setpoint(idle=True), flying])
    assert twin.update_batch(idle, NavBatch.of(bad), DT_S).motor_upper[1] == 0.0
    chain.update_batch(idle, NavBatch.of(bad), DT_S)
    a = chain.update_batch(sps, NavBatch.of(good), DT_S)
    b = twin.update_batch(sps, NavBatch.of(good), DT_S)
    assert a.frames() == b.frames()


def test_row_counts_must_agree() -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    chain = baseline_control(registry, 2)
    with pytest.raises(ValueError, match="rows"):
        chain.update_batch(SetpointBatch.of([Setpoint(idle=True)] * 3),
                           NavBatch.of([nav_at(0, 0)] * 3), DT_S)  # fmt: skip
    with pytest.raises(ValueError, match="one vehicle"):
        chain.update(Setpoint(idle=True), nav_at(0, 0), DT_S)
    with pytest.raises(ValueError, match="rows"):
        ControlChain(CascadedPid(registry, 2), make_mixer(registry, 3))
    with pytest.raises(ValueError, match="parameter sets"):
        CascadedPid([registry, registry], 3)


def test_setpoint_batch_from_arrays_is_the_stack_of_setpoints() -> None:
    goals = np.array([[1.0, 2.0, -1.5], [0.0, -1.0, -2.0]])
    made = SetpointBatch.make(2, pos_ned_m=goals, yaw_rad=np.array([0.3, -0.2]))
    stacked = SetpointBatch.of(
        [Setpoint(pos_ned_m=g, yaw_rad=y) for g, y in zip(goals, (0.3, -0.2), strict=True)]
    )
    for name in SetpointBatch.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(made, name), getattr(stacked, name))
    with pytest.raises(ValueError, match="does not fit"):
        SetpointBatch.make(2, vel_ned_mps=np.zeros((3, 3)))


def test_demand_array_layout() -> None:
    d = DemandBatch.from_array(np.array([[1.0, 0.1, 0.2, -0.3]]))
    assert d.row(0) == ControlDemand(1.0, 0.1, 0.2, -0.3)
    with pytest.raises(ValueError, match="N, 4"):
        DemandBatch.from_array(np.zeros((2, 3)))


def test_every_controller_and_mixer_of_the_registry_fits_the_protocols() -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    assert isinstance(CascadedPid(ParamRegistry(CASCADED_PID_PARAMS)), Controller)
    for a in (airframe("coax"), airframe("xcell")):
        registry.set("CA_AIRFRAME", a.index)
        mixer = make_mixer(registry, 4)
        assert type(mixer).__name__.lower().startswith(a.name[:4]) and mixer.n == 4
    with pytest.raises(ValueError, match="known"):
        airframe("tricopter")
    assert {g[0].name for g in MIXER_PARAMS} >= {"CA_AIRFRAME", "MOT_HOVER_U", "XC_HOVER_COL"}


def test_xcell_batch_equals_single_mixes() -> None:
    registry = ParamRegistry(MIXER_PARAMS)
    rng = np.random.default_rng(3)
    demands = [ControlDemand(*rng.uniform([0.0, -1.5, -1.5, -1.5], [2.5, 1.5, 1.5, 1.5]))
               for _ in range(20)]  # fmt: skip
    batch = XCellMixer(registry, 20).mix_batch(np.arange(20), DemandBatch.of(demands))
    single = XCellMixer(registry)
    for i, d in enumerate(demands):
        assert batch.result(i) == single.mix(i, d)


def test_an_idle_vehicle_may_have_no_estimate() -> None:
    """One row runs the kernels on Python floats, which raise where numpy would return NaN:
    an idle vehicle's estimate is not checked, so its NaNs must pass through quietly."""
    chain = baseline_control(ParamRegistry(CONTROL_PARAMS))
    nan3 = np.full(3, math.nan)
    nav = NavState(0, nan3, nan3, np.full(4, math.nan), nan3, nan3)
    act = chain.update(Setpoint(idle=True), nav, DT_S)
    assert (act.motor_upper, act.motor_lower, act.servo_roll, act.servo_pitch) == (0, 0, 0, 0)
    with pytest.raises(ValueError, match="pos_ned_m"):
        chain.update(Setpoint(pos_ned_m=np.zeros(3)), nav, DT_S)
