"""Flock measures (gcs/flock_metrics.py) by hand, and the flock criteria on synthetic flights:
each passes what it should and fails what it should."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs import flock_metrics as fm
from ultraswarm.criteria import Flown, is_flock_kind, judge, stack
from ultraswarm.pilot import FlightRecord, OffsetCommand, Window

pytestmark = pytest.mark.unit

T_S = np.arange(0.0, 10.0, 0.01)


def test_distances_by_hand() -> None:
    pos = np.array([[0.0, 0, 0], [3.0, 4.0, 0], [0, 0, -2.0]])
    d = fm.pairwise_distances(pos)
    assert d[0, 1] == 5.0 and d[0, 2] == 2.0 and d[1, 2] == pytest.approx(math.sqrt(29))
    assert np.all(np.isinf(np.diag(d)))
    assert float(fm.min_pairwise_distance(pos)) == 2.0
    np.testing.assert_allclose(fm.nearest_neighbor_distances(pos), [2.0, 5.0, 2.0])
    # Leading time axes.
    two = np.stack([pos, pos * 2])
    np.testing.assert_allclose(fm.min_pairwise_distance(two), [2.0, 4.0])


def test_polarisation_by_hand() -> None:
    same = np.array([[1.0, 0, 0], [0.5, 0, 0], [2.0, 0, 0]])
    assert float(fm.polarisation(same)) == pytest.approx(1.0)
    opposite = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    assert float(fm.polarisation(opposite)) == pytest.approx(0.0)
    right_angle = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    assert float(fm.polarisation(right_angle)) == pytest.approx(math.sqrt(2) / 2)
    hovering = np.array([[0.01, 0, 0], [0, 0.02, 0], [1.0, 0, 0]])
    assert math.isnan(float(fm.polarisation(hovering)))  # one mover: no direction to agree on


def test_components_and_collisions_and_arena() -> None:
    pos = np.array([[0.0, 0, -1], [2.0, 0, -1], [4.0, 0, -1], [10.0, 0, -1]])
    assert fm.connected_components(pos, 2.5) == 2  # a chain of three, and one far away
    assert fm.connected_components(pos, 1.5) == 4
    assert fm.connected_components(pos[:0], 1.0) == 0
    assert fm.collision_pairs(pos, 0.171) == []
    touch = np.stack([pos, pos + np.array([[0, 0, 0], [-1.7, 0, 0], [0, 0, 0], [0, 0, 0]])])
    assert fm.collision_pairs(touch, 0.171) == [(0, 1)]  # 0.30 m apart at the second instant
    np.testing.assert_array_equal(fm.outside_arena(pos, 6.0, 6.0), [False, False, False, True])


def test_offset_errors_from_centroid_and_leader() -> None:
    pos = np.array([[1.0, 0, -2], [-1.0, 0, -2]])
    offsets = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    np.testing.assert_allclose(fm.offset_errors(pos, offsets), [0.0, 0.0])
    np.testing.assert_allclose(fm.offset_errors(pos, np.zeros((2, 3))), [1.0, 1.0])
    # Leader 0 with the follower 2 m south of it: the follower at -1 is 0 m off.
    lead = np.array([[0.0, 0, 0], [-2.0, 0, 0]])
    np.testing.assert_allclose(fm.offset_errors(pos, lead, leader_index=0), [0.0, 0.0])


# ------------------------------------------------------------------ criteria on synthetic runs
def _run(n, e, vn=0.0, ve=0.0, d=-2.0) -> dict[str, np.ndarray]:
    z = np.zeros_like(T_S)
    run = {k: z.copy() for k in ("qx", "qy", "qz", "vd", "armed", "on_ground")}
    run.update(
        t_us=T_S * 1e6,
        n=np.broadcast_to(n, T_S.shape).astype(float),
        e=np.broadcast_to(e, T_S.shape).astype(float),
        d=np.full_like(T_S, d),
        vn=np.broadcast_to(vn, T_S.shape).astype(float),
        ve=np.broadcast_to(ve, T_S.shape).astype(float),
        qw=np.ones_like(T_S),
    )
    return run


def _flock(runs, record=None) -> Flown:
    rec = record or FlightRecord()
    for i in runs:
        rec.windows.setdefault(i, []).append(Window("fly", 1.0, 9.0))
    return Flown(0, {}, runs, rec, [])


def test_polarisation_criterion_passes_a_migrating_flock_and_fails_a_scatter() -> None:
    crit = {"kind": "polarisation", "window": "fly", "min": 0.95}
    assert is_flock_kind(crit)
    aligned = {1: _run(T_S * 0.4, 0.0, vn=0.4), 2: _run(T_S * 0.4, 2.0, vn=0.4, ve=0.05)}
    v = judge(crit, _flock(aligned))
    assert v.passed and v.sysid == 0 and v.figure > 0.99
    scatter = {1: _run(T_S * 0.4, 0.0, vn=0.4), 2: _run(0.0, T_S * 0.4 + 2, ve=0.4)}
    assert not judge(crit, _flock(scatter)).passed  # 0.707


def test_lattice_components_separation_collisions_and_arena_criteria() -> None:
    runs = {1: _run(0.0, 0.0), 2: _run(1.8, 0.0), 3: _run(0.0, 1.8)}
    assert judge({"kind": "nearest_neighbor", "min_m": 1.5, "max_m": 2.1}, _flock(runs)).passed
    packed = {1: _run(0.0, 0.0), 2: _run(1.1, 0.0), 3: _run(0.0, 1.1)}
    v = judge({"kind": "nearest_neighbor", "min_m": 1.5, "max_m": 2.1}, _flock(packed))
    assert not v.passed and v.figure == pytest.approx(1.1)
    assert judge({"kind": "connected", "radius_m": 3.0}, _flock(runs)).passed
    apart = {1: _run(0.0, 0.0), 2: _run(5.0, 0.0)}
    assert not judge({"kind": "connected", "radius_m": 3.0}, _flock(apart)).passed
    sep = judge({"kind": "flock_separation", "min_m": 1.0}, _flock(runs))
    assert sep.passed and sep.figure == pytest.approx(1.8)
    assert judge({"kind": "flock_separation", "min_m": 1.0}, _flock(packed)).passed  # 1.1 m
    crash = {1: _run(0.0, 0.0), 2: _run(np.where(T_S > 5, 0.2, 2.0), 0.0)}
    v = judge({"kind": "collisions"}, _flock(crash))
    assert not v.passed and v.figure == 1.0 and "1-2" in v.detail
    assert judge({"kind": "collisions"}, _flock(runs)).passed
    wander = {1: _run(np.where(T_S > 8, 6.5, 0.0), 0.0), 2: _run(1.0, 0.0)}
    v = judge({"kind": "time_outside", "max_s": 0.5}, _flock(wander))
    assert not v.passed and v.figure == pytest.approx(2.0, abs=0.02)


def test_offset_error_uses_the_commanded_offsets() -> None:
    runs = {1: _run(1.1, 0.0), 2: _run(-1.0, 0.0)}
    rec = FlightRecord()
    rec.offsets[1] = [OffsetCommand(0.5, 0, 0, (1.0, 0.0, 0.0))]
    rec.offsets[2] = [OffsetCommand(0.5, 0, 0, (-1.0, 0.0, 0.0))]
    flown = _flock(runs, rec)
    crit = {"kind": "offset_error", "window": "fly", "max_m": 0.2}
    v1 = judge(crit, Flown(1, runs[1], runs, flown.record, []))
    # Centroid 0.05 m north; vehicle 1 wants 1.05, is at 1.1: 0.05 m off.
    assert v1.passed and v1.figure == pytest.approx(0.05)
    assert not judge({**crit, "max_m": 0.01}, Flown(1, runs[1], runs, flown.record, [])).passed
    none = judge(crit, Flown(1, runs[1], runs, _flock(runs).record, []))
    assert not none.passed and "no offset" in none.detail


def test_stack_aligns_vehicles_on_shared_instants() -> None:
    a, b = _run(0.0, 0.0), _run(1.0, 0.0)
    b = {k: v[10:] for k, v in b.items()}
    st = stack({2: b, 1: a})
    assert st.ids == [1, 2] and st.pos.shape == (len(T_S) - 10, 2, 3)
    assert st.t_s[0] == pytest.approx(0.1)


def test_flock_criteria_of_a_run_that_never_flew_fail_instead_of_raising() -> None:
    # A SITL whose autopilots never answered leaves no truth: every flock criterion is a failed
    # verdict beside the run's error, not an exception that hides it.
    empty = _flock({})
    for crit in (
        {"kind": "polarisation", "window": "migrate", "min": 0.95},
        {"kind": "flock_separation", "window": "migrate", "min_m": 1.0},
    ):
        assert not judge(crit, empty).passed
