"""Fixtures: a vehicle resting on the arena floor, aligned, with a ground station beside it.

Tests of protocols that never arm can ask for a vehicle that has only taken a few frames with
`@pytest.mark.quick_vehicle` (the estimator's alignment is what makes the full one slow)."""

from __future__ import annotations

import pytest

from tests.contract.harness import Gcs, RestingWorld, make_vehicle


def pytest_configure(config):
    config.addinivalue_line("markers", "quick_vehicle: a vehicle stepped briefly, not aligned")


SETTLE_S = 2.5  # past the estimator's ground alignment


QUICK_S = 0.1  # protocol tests that never arm need frames, not an aligned estimator


def settled_world(tmp_path, seconds: float) -> RestingWorld:
    vehicle = make_vehicle(params_path=tmp_path / "vehicle.params")
    w = RestingWorld(vehicle)
    w.run_s(seconds)
    return w


@pytest.fixture
def world(tmp_path, request):
    quick = request.node.get_closest_marker("quick_vehicle") is not None
    return settled_world(tmp_path, QUICK_S if quick else SETTLE_S)


@pytest.fixture
def vehicle(world):
    return world.vehicle


@pytest.fixture
def gcs(vehicle):
    g = Gcs(vehicle)
    g.take()  # drop the telemetry of the settling run
    return g
