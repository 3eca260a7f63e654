"""The flight inputs that used to be endpoint state, as typed values through the commander's API:
neighbour reports (the table is commander-side), the flock offset and the reboot request."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.commander_api import (
    RESULT_DENIED,
    FlockOffset,
    FlockReference,
    FlockYawPolicy,
    RebootRequest,
)
from autopilot.guidance.neighbors import Neighbor, NeighborFrame, NeighborTable
from flightcore.modes import FlightMode
from tests.unit.test_commander_sim import PointMassSim

pytestmark = pytest.mark.unit


def report(sysid: int, measured_us: int, x: float = 1.0, vel=(0.1, 0.0, 0.0)) -> Neighbor:
    return Neighbor(sysid, measured_us, np.array([x, 2.0, -1.0]), np.array(vel), 0.5)


def test_neighbor_table_keeps_the_newest_valid_report_and_counts_losses() -> None:
    table = NeighborTable()
    assert table.add(NeighborFrame(1, 65534, 0, (report(2, 1000), report(3, 1000)))) == 2
    # seq wraps 65534 -> 1: frames 65535 and 0 lost. A late older fix of 2 does not overwrite.
    later = (report(2, 500, x=9.0), report(1, 2000), report(0, 2000), report(4, 2000, x=math.nan))
    assert table.add(NeighborFrame(1, 1, 0, later)) == 0
    assert table.lost_frames == 2 and table.rejected_entries == 3  # own id, id 0, no position
    # A further part of the same frame counts no loss; a non-finite velocity becomes unknown.
    assert table.add(NeighborFrame(1, 1, 1, (report(5, 2000, vel=(math.inf, 0, 0)),))) == 1
    assert table.lost_frames == 2
    fresh = table.fresh(2000, 0.0015)
    assert [n.sysid for n in fresh] == [2, 3, 5] and fresh[0].pos_ned_m[0] == 1.0
    assert np.all(np.isnan(fresh[2].vel_ned_mps))
    assert [n.sysid for n in table.fresh(2000, 0.0005)] == [5]
    assert table.stale_count(2000, 0.0005) == 2
    table.prune(2000, 0.0005)
    assert len(table) == 1


def test_flock_offset_is_validated_kept_and_reported() -> None:
    sim = PointMassSim()
    sim.settle()
    cmd = sim.cmd
    assert cmd.status().flock_offset is None
    good = FlockOffset(
        FlockReference.LEADER, 3, FlockYawPolicy.FIXED, math.radians(270.0), np.array([1, 0, 0])
    )
    assert cmd.set_flock_offset(sim.t_us, good).accepted
    kept = cmd.status().flock_offset
    assert kept is not None and kept.leader_sysid == 3
    assert kept.yaw_rad == pytest.approx(-math.pi / 2)  # wrapped to -pi..pi
    blind_yaw = FlockOffset(FlockReference.CENTROID, 0, FlockYawPolicy.FIXED, math.nan, np.zeros(3))
    res = cmd.set_flock_offset(sim.t_us, blind_yaw)
    assert res.result == RESULT_DENIED and res.text == "flock yaw nan deg refused"
    far = FlockOffset(FlockReference.CENTROID, 0, FlockYawPolicy.HOLD, 0.0, np.array([30, 0, 0]))
    assert "at most 20 m" in cmd.set_flock_offset(sim.t_us, far).text
    assert cmd.status().flock_offset is kept  # refused ones change nothing
    free_yaw = FlockOffset(FlockReference.CENTROID, 0, FlockYawPolicy.HOLD, math.nan, np.zeros(3))
    assert cmd.set_flock_offset(sim.t_us, free_yaw).accepted
    kept = cmd.status().flock_offset
    assert kept is not None and kept.yaw_rad == 0.0  # not given: 0, never NaN


def test_reboot_is_requested_through_the_commander_only_when_disarmed() -> None:
    sim = PointMassSim()
    sim.armed_and_hovering(1.0)
    res = sim.cmd.request_reboot(sim.t_us, RebootRequest.REBOOT)
    assert res.result == RESULT_DENIED and res.text == "no reboot while armed"
    assert sim.cmd.status().reboot_requested is RebootRequest.NONE
    assert sim.cmd.disarm(sim.t_us, force=True).accepted
    assert sim.cmd.request_reboot(sim.t_us, RebootRequest.SHUTDOWN).accepted
    assert sim.cmd.status().reboot_requested == 2


def test_forced_arming_without_a_position_keeps_a_finite_home() -> None:
    """Found by the refactor's seeded storms: a forced arming while the estimate had no position
    made home NaN, and a later TAKEOFF raised in the middle of its mode change."""
    sim = PointMassSim()
    sim.settle()
    seeing = sim.nav
    blind = True
    sim.nav = lambda: (  # type: ignore[method-assign]
        dataclasses.replace(seeing(), pos_ned_m=np.full(3, math.nan)) if blind else seeing()
    )
    sim.run(0.1)
    assert sim.cmd.arm(sim.t_us, force=True).accepted
    assert np.all(np.isfinite(sim.cmd.status().home_ned_m))
    blind = False
    sim.run(0.1)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.TAKEOFF).accepted
    sim.run(6.0, until=lambda: sim.cmd.mode is FlightMode.HOLD)
    assert sim.cmd.mode is FlightMode.HOLD and sim.alt_m() == pytest.approx(1.0, abs=0.05)
