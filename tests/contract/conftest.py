"""Fixtures: a vehicle resting on the arena floor, aligned, with a ground station beside it."""

from __future__ import annotations

import pytest

from tests.contract.harness import Gcs, RestingWorld, make_vehicle

SETTLE_S = 2.5  # past the estimator's ground alignment


@pytest.fixture
def world(tmp_path):
    vehicle = make_vehicle(params_path=tmp_path / "vehicle.params")
    w = RestingWorld(vehicle)
    w.run_s(SETTLE_S)
    return w


@pytest.fixture
def vehicle(world):
    return world.vehicle


@pytest.fixture
def gcs(vehicle):
    g = Gcs(vehicle)
    g.take()  # drop the telemetry of the settling run
    return g
