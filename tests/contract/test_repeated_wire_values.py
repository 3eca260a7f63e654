"""Values the pure layers repeat from the dialect so that they need no MAVLink import: each one
held to the dialect's own."""

from __future__ import annotations

import pytest

import autopilot.commander_api as api
import flightcore.modes as modes
from dialect import mavlink

pytestmark = pytest.mark.contract


def test_standard_modes_are_the_dialects() -> None:
    names = [n for n in dir(modes) if n.startswith("STANDARD_MODE_")]
    assert len(names) == 7
    for name in names:
        assert getattr(modes, name) == getattr(mavlink, f"MAV_{name}"), name
    for number, mode in modes.STANDARD_MODES.items():
        assert mode.standard_mode == number


@pytest.mark.parametrize(
    ("ours", "prefix"),
    [
        (api.FlockReference, "US_FLOCK_REFERENCE_"),
        (api.FlockYawPolicy, "US_FLOCK_YAW_POLICY_"),
        (api.Severity, "MAV_SEVERITY_"),
        (api.LandedState, "MAV_LANDED_STATE_"),
    ],
)
def test_commander_api_enums_are_the_dialects(ours, prefix: str) -> None:
    theirs = {n[len(prefix) :]: getattr(mavlink, n) for n in dir(mavlink) if n.startswith(prefix)}
    theirs.pop("ENUM_END", None)
    assert {m.name: int(m) for m in ours} == theirs


def test_command_results_are_the_dialects() -> None:
    for name in ("ACCEPTED", "TEMPORARILY_REJECTED", "DENIED", "UNSUPPORTED", "FAILED"):
        assert getattr(api, f"RESULT_{name}") == getattr(mavlink, f"MAV_RESULT_{name}")
    assert api.RESULT_IN_PROGRESS == mavlink.MAV_RESULT_IN_PROGRESS
