"""The mode registry: every registered mode is offered to ground stations and named by the GCS,
and a new mode is one class plus one registry entry (admitted, flown, listed, watched by the
failsafes), shown with a stand-in under FLOCK's identity, the one without a file."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.commander import Commander
from autopilot.commander.mode import IDLE, Mode, ModeContext, ModeFlags
from autopilot.commander.modes.hold import HoldMode
from autopilot.commander.registry import MODES, ModeRegistry
from autopilot.commander_api import RESULT_DENIED
from autopilot.mavlink.mode_info import AVAILABLE_MODES, mode_properties
from autopilot.setpoint import Setpoint
from dialect import mavlink
from flightcore.modes import FlightMode
from gcs.modes import MODE_NAMES
from tests.unit.test_commander_sim import PointMassSim

pytestmark = pytest.mark.unit


def test_every_registered_mode_is_available_and_named_by_the_gcs() -> None:
    assert len(MODES) == 10
    for mode in MODES:
        assert mode in AVAILABLE_MODES
        assert mode.name in MODE_NAMES
        selectable = MODES.flags(mode).user_selectable
        not_selectable = mode_properties(mode) & mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
        assert bool(not_selectable) is not selectable
    # FLOCK is an identity without a file: listed, not selectable, refused.
    assert FlightMode.FLOCK not in MODES and FlightMode.FLOCK in AVAILABLE_MODES
    assert mode_properties(FlightMode.FLOCK) == mavlink.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
    with pytest.raises(KeyError, match="FLOCK has no mode file"):
        MODES.flags(FlightMode.FLOCK)
    with pytest.raises(ValueError, match="HOLD registered twice"):
        MODES.with_mode(HoldMode)


class DriftNorth(Mode):
    """A mode a test adds: fly north at 0.3 m/s at the height where it was entered."""

    identity = FlightMode.FLOCK
    flags = ModeFlags(needs_position=True, may_lift_off=True)

    def __init__(self) -> None:
        self.z_m = 0.0

    def entry_problem(self, ctx: ModeContext, t_us: int) -> str:
        if why := ctx.refused_without_position(self.identity):
            return why
        return "" if ctx.armed else "FLOCK refused: not armed"

    def enter(self, ctx: ModeContext, t_us: int) -> bool:
        self.z_m = float(ctx.nav.pos_ned_m[2])
        return True

    def step(self, ctx: ModeContext, t_us: int, dt_s: float) -> Setpoint:
        if ctx.landed:
            return IDLE
        return Setpoint(
            pos_ned_m=np.array([np.nan, np.nan, self.z_m]),
            vel_ned_mps=np.array([0.3, 0.0, 0.0]),
            yaw_rad=0.0,
        )


def test_a_new_mode_is_one_class_and_one_registry_entry() -> None:
    modes: ModeRegistry = MODES.with_mode(DriftNorth)
    sim = PointMassSim()
    sim.cmd = Commander(sim.registry, modes=modes)
    sim.settle()
    # Admitted by its own entry check (disarmed: refused), then flown.
    res = sim.cmd.set_mode(sim.t_us, FlightMode.FLOCK)
    assert res.result == RESULT_DENIED and res.text == "FLOCK refused: not armed"
    sim.armed_and_hovering(1.0)
    assert sim.cmd.set_mode(sim.t_us, FlightMode.FLOCK).accepted
    assert sim.cmd.status().mode is FlightMode.FLOCK  # the heartbeat's custom mode
    sim.run(3.0)
    assert sim.vel[0] == pytest.approx(0.3, abs=0.02)
    assert sim.alt_m() == pytest.approx(1.0, abs=0.05)
    assert "Mode FLOCK" in sim.event_texts()
    # Listed as selectable in AVAILABLE_MODES of a vehicle flying this registry.
    assert mode_properties(FlightMode.FLOCK, modes) == 0
    # Its flags reach the failsafes: it flies on the position, so mocap loss holds.
    sim.mocap_ok = False
    sim.run(1.0, until=lambda: sim.cmd.mode is FlightMode.HOLD)
    assert sim.cmd.mode is FlightMode.HOLD
    assert "Failsafe: mocap lost, holding" in sim.event_texts()
    # The vehicle's own registry still refuses it.
    assert PointMassSim().cmd.set_mode(0, FlightMode.FLOCK).text == "flock mode not available"
