"""FLOCK and separation inside the commander, on point-mass vehicles that hear each other through
neighbour frames (the relay's reports, 30 Hz): entry checks, formations held and reshaped, the
goal moved by a reposition, the stale feed held at a layer, the keep-out in HOLD and POSCTL,
pilots warned in MANUAL, moves towards stale neighbours refused, the status for telemetry."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from autopilot.commander_api import FlockOffset, FlockReference, FlockYawPolicy, ManualInput
from autopilot.guidance.neighbors import Neighbor, NeighborFrame
from flightcore.modes import FlightMode
from tests.unit.test_commander_sim import DT_US, PointMassSim

pytestmark = pytest.mark.unit

FRAME_EVERY = 3  # steps: about 33 Hz, the relay's 30


def flock_of(sim: PointMassSim):
    """The FLOCK output of a vehicle that flies FLOCK."""
    out = sim.cmd.status().flock
    assert out is not None, f"vehicle in {sim.cmd.mode.name}, not FLOCK"
    return out


class Fleet:
    """Point-mass vehicles 1..n; every FRAME_EVERY steps each hears the others' true positions
    and velocities as one relay frame (unless `deaf` holds its sysid)."""

    def __init__(self, starts: list[tuple[float, float, float]], params=None) -> None:
        self.sims = {
            i + 1: PointMassSim(params, seed=i, start_ned_m=p) for i, p in enumerate(starts)
        }
        self.seq = 0
        self.steps = 0
        self.deaf: set[int] = set()
        self.dmin = math.inf

    def step(self) -> None:
        self.steps += 1
        if self.steps % FRAME_EVERY == 0:
            self.seq = (self.seq + 1) & 0xFFFF
            for i, sim in self.sims.items():
                if i in self.deaf:
                    continue
                reports = tuple(
                    Neighbor(j, other.t_us, other.pos.copy(), other.vel.copy(), 0.0)
                    for j, other in self.sims.items()
                    if j != i
                )
                sim.cmd.neighbor_reports(NeighborFrame(i, self.seq, 0, reports))
        for sim in self.sims.values():
            sim.step()
        for a, b in itertools.combinations(self.sims.values(), 2):
            self.dmin = min(self.dmin, float(np.linalg.norm(a.pos - b.pos)))

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds * 1e6 / DT_US)):
            self.step()

    @property
    def t_us(self) -> int:
        return next(iter(self.sims.values())).t_us

    def all(self, method: str, *args) -> list:
        return [getattr(s.cmd, method)(self.t_us, *args) for s in self.sims.values()]

    def airborne(self, alt_m: float = 1.5) -> None:
        self.run(0.5)
        assert all(r.accepted for r in self.all("arm"))
        assert all(r.accepted for r in self.all("takeoff", alt_m))
        self.run(8.0)
        assert all(s.cmd.mode is FlightMode.HOLD for s in self.sims.values())

    def centroid(self) -> np.ndarray:
        return np.mean([s.pos for s in self.sims.values()], axis=0)


def offset(n: float, e: float, ref=FlockReference.CENTROID, leader=0) -> FlockOffset:
    return FlockOffset(ref, leader, FlockYawPolicy.HOLD, 0.0, np.array([n, e, 0.0]))


LINE3 = [(0.0, -2.0, 0.0), (0.0, 0.0, 0.0), (0.0, 2.0, 0.0)]


def test_flock_entry_needs_armed_airborne_and_fresh_neighbour_data() -> None:
    fleet = Fleet(LINE3)
    fleet.run(0.5)
    one = fleet.sims[1].cmd
    assert one.set_mode(fleet.t_us, FlightMode.FLOCK).text == "FLOCK refused: not armed"
    assert one.arm(fleet.t_us).accepted
    assert one.set_mode(fleet.t_us, FlightMode.FLOCK).text == "FLOCK refused: on the ground"
    deaf = Fleet(LINE3)
    deaf.deaf = {1, 2, 3}
    deaf.airborne()
    text = deaf.sims[1].cmd.set_mode(deaf.t_us, FlightMode.FLOCK).text
    assert text == "FLOCK refused: no fresh neighbour data"
    fleet.airborne()
    assert all(r.accepted for r in fleet.all("set_mode", FlightMode.FLOCK))
    status = fleet.sims[2].cmd.status()
    assert status.mode is FlightMode.FLOCK


def test_a_formation_holds_its_offsets_and_migrates_to_the_goal_without_leaving_flock() -> None:
    fleet = Fleet(LINE3)
    fleet.airborne()
    for i, sim in fleet.sims.items():
        assert sim.cmd.set_flock_offset(fleet.t_us, offset(0.0, 2.2 * (i - 2))).accepted
    assert all(r.accepted for r in fleet.all("set_mode", FlightMode.FLOCK))
    fleet.run(8.0)
    errors = [flock_of(s).offset_error_m for s in fleet.sims.values()]
    assert max(errors) < 0.2, errors
    goal = np.array([2.5, 0.0, -1.5])
    assert all(r.accepted for r in fleet.all("reposition", goal, None))
    fleet.run(20.0)
    assert all(s.cmd.mode is FlightMode.FLOCK for s in fleet.sims.values())
    assert "Flock goal set" in fleet.sims[1].event_texts()
    assert np.linalg.norm(fleet.centroid() - goal) < 0.25
    assert fleet.dmin >= 1.9  # the formation's 2.2 m, never squeezed
    # A new offset reshapes it: a 2 m triangle about the centroid, flown apart.
    tri = [(1.15, 0.0), (-0.58, -1.0), (-0.58, 1.0)]
    for (n, e), sim in zip(tri, fleet.sims.values(), strict=True):
        assert sim.cmd.set_flock_offset(fleet.t_us, offset(n, e)).accepted
    fleet.run(10.0)
    errors = [flock_of(s).offset_error_m for s in fleet.sims.values()]
    assert max(errors) < 0.2, errors
    assert fleet.dmin >= 1.0  # the keep-out


# A vehicle never moves closer to a stale neighbour within its required distance (keep-out +
# tracking room + the largest uncertainty, 2.1 m, from a drifting prediction): what its climb to
# the layer overshoots would stay. 2.8 m apart, the layer is all that moves it.
WIDE_LINE3 = [(0.0, -2.8, 0.0), (0.0, 0.0, 0.0), (0.0, 2.8, 0.0)]


def test_a_stale_feed_holds_at_the_layer_and_flocking_resumes() -> None:
    fleet = Fleet(WIDE_LINE3)
    fleet.airborne(1.5)
    assert all(r.accepted for r in fleet.all("set_mode", FlightMode.FLOCK))
    fleet.run(2.0)
    fleet.deaf = {2}
    fleet.run(4.0)
    two = fleet.sims[2]
    assert "Flock: hold: neighbours stale" in two.event_texts()
    assert flock_of(two).state == "hold: neighbours stale"
    assert two.alt_m() == pytest.approx(2.0, abs=0.1)  # sysid 2: the second layer (FLK_ALT_MIN 1)
    assert two.cmd.mode is FlightMode.FLOCK
    fleet.deaf = set()
    fleet.run(1.0)
    assert two.event_texts()[-1] == "Flock: flocking"
    assert fleet.dmin >= 1.0  # the keep-out


def test_status_says_what_flock_does_and_nothing_outside_it() -> None:
    fleet = Fleet(LINE3)
    fleet.airborne()
    st = fleet.sims[2].cmd.status()
    assert st.flock is None and st.separation is not None
    assert st.separation.nearest_m == pytest.approx(2.0, abs=0.05)
    fleet.all("set_mode", FlightMode.FLOCK)
    fleet.run(1.0)
    out = fleet.sims[2].cmd.status().flock
    assert out is not None and out.heard == 2 and out.stale == 0
    assert math.isnan(out.offset_error_m)  # free flocking
    assert 0.0 <= out.data_age_s < 0.1


def test_a_point_taken_by_a_neighbour_is_not_flown_to() -> None:
    fleet = Fleet([(0.0, 0.0, 0.0), (0.0, 2.0, 0.0)])
    fleet.airborne()
    # Vehicle 2 is sent 0.4 m from vehicle 1, which holds: it stops at the keep-out, finds
    # itself in deadlock and, the higher id, yields to its required distance (keep-out 1 m +
    # tracking room 0.1 m) and a sidestep (0.5 m).
    assert fleet.sims[2].cmd.reposition(fleet.t_us, np.array([0.0, 0.4, -1.5]), None).accepted
    fleet.run(10.0)
    assert fleet.dmin >= 1.0
    assert "Deadlock with 1: yielding" in fleet.sims[2].event_texts()
    d = np.linalg.norm(fleet.sims[1].pos - fleet.sims[2].pos)
    assert d == pytest.approx(1.6, abs=0.1)
    # The other way round: vehicle 1 (lower id) holds at its cell's edge (1.1 m); vehicle 2,
    # holding its own point, is not in deadlock and does not move: both hold apart.
    fleet2 = Fleet([(0.0, 0.0, 0.0), (0.0, 2.0, 0.0)])
    fleet2.airborne()
    assert fleet2.sims[1].cmd.reposition(fleet2.t_us, np.array([0.0, 1.6, -1.5]), None).accepted
    fleet2.run(10.0)
    assert "Deadlock with 2: holding" in fleet2.sims[1].event_texts()
    d = np.linalg.norm(fleet2.sims[1].pos - fleet2.sims[2].pos)
    assert d == pytest.approx(1.1, abs=0.08)


def test_posctl_pilot_is_steered_round_a_neighbour_and_manual_only_warned() -> None:
    fleet = Fleet([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0)])
    fleet.airborne()
    one = fleet.sims[1]
    forward = ManualInput(fleet.t_us, 1.0, 0.0, 0.5, 0.0)  # full stick north, at vehicle 2
    one.cmd.manual_input(forward)
    assert one.cmd.set_mode(fleet.t_us, FlightMode.POSCTL).accepted
    for _ in range(1500):
        one.cmd.manual_input(ManualInput(fleet.t_us, 1.0, 0.0, 0.5, 0.0))
        fleet.step()
        if one.pos[0] > 3.5:
            break
    assert one.pos[0] > 3.5 and abs(one.pos[1]) > 0.3  # stepped aside and went past
    assert fleet.dmin >= 1.0  # the keep-out
    # MANUAL flies attitude: the default policy (SEP_STICK 1) only warns.
    manual = Fleet([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0)])
    manual.airborne()
    pilot = manual.sims[1]
    pilot.cmd.manual_input(ManualInput(manual.t_us, 0.3, 0.0, 0.5, 0.0))
    assert pilot.cmd.set_mode(manual.t_us, FlightMode.MANUAL).accepted
    for _ in range(150):
        pilot.cmd.manual_input(ManualInput(manual.t_us, 0.3, 0.0, 0.5, 0.0))
        manual.step()
    assert any(t.startswith("Proximity: 2 at") for t in pilot.event_texts())
    assert pilot.setpoint.pitch_rad is not None  # the pilot's attitude, untouched


def test_a_move_towards_a_stale_neighbour_is_refused() -> None:
    fleet = Fleet([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0)])
    fleet.airborne()
    fleet.deaf = {1}
    fleet.run(2.0)  # vehicle 1's data of vehicle 2 is 2 s old: stale
    one = fleet.sims[1].cmd
    res = one.reposition(fleet.t_us, np.array([5.0, 0.0, -1.5]), None)
    assert not res.accepted and res.text.startswith("Reposition refused: 2 stale")
    assert one.reposition(fleet.t_us, np.array([-2.0, 0.0, -1.5]), None).accepted  # away
