"""The evolved controller (autopilot/control/neural.py): the batched forward pass is the single
call, modules are uncoupled, the controller file round-trips and every bad file is refused."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from autopilot.control import CONTROL_PARAMS, CascadedPid, NavBatch, SetpointBatch
from autopilot.control.neural import (
    COLLECTIVE_SPAN,
    ControllerFile,
    ControllerFileError,
    NetworkLayout,
    NeuralController,
    NeuralNetwork,
    forward,
    observe,
    parse_controller_file,
)
from autopilot.nav_state import NavState
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from flightcore.rotation import quat_from_euler

pytestmark = pytest.mark.unit


def _file(task: str = "waypoint", seed: int = 0) -> ControllerFile:
    layout = NetworkLayout(task)
    genome = np.random.default_rng(seed).normal(0, 0.5, layout.genome_size)
    return ControllerFile("coax", {task: NeuralNetwork(layout, genome)}, {"model": "m.json"})


def test_batched_forward_equals_the_single_call() -> None:
    layout = NetworkLayout("waypoint")
    rng = np.random.default_rng(1)
    genomes = rng.normal(0, 0.5, (7, layout.genome_size))
    obs = rng.normal(0, 1.0, (7, 5, 12))
    batched = forward(layout, genomes, obs)
    for p in range(7):
        net = NeuralNetwork(layout, genomes[p])
        for k in range(5):
            np.testing.assert_allclose(net.demand(obs[p, k]), batched[p, k], rtol=1e-14)


def test_modules_are_uncoupled_and_read_their_own_inputs() -> None:
    layout = NetworkLayout("waypoint")
    genome = np.random.default_rng(2).normal(0, 0.5, (1, layout.genome_size))
    obs = np.zeros((1, 1, 12))
    base = forward(layout, genome, obs)[0, 0]
    # dx (index 9) is an input of the longitudinal module only: servo_pitch alone changes.
    obs[0, 0, 9] = 1.0
    moved = forward(layout, genome, obs)[0, 0]
    assert moved[3] != base[3] and np.all(moved[:3] == base[:3])
    # A zero genome flies centred controls at hover collective.
    zero = forward(layout, np.zeros((1, layout.genome_size)), np.ones((1, 1, 12)))[0, 0]
    np.testing.assert_array_equal(zero, [1.0, 0.0, 0.0, 0.0])
    assert layout.genome_size == 2 * (3 * 5 + 4) + 2 * (3 * 3 + 4)


def test_observation_in_body_axes() -> None:
    # Heading east (yaw 90 deg), flying east at 1 m/s, waypoint 2 m east and 1 m up.
    euler = np.array([0.0, 0.0, np.pi / 2])
    obs = observe(
        "waypoint", euler, np.zeros(3), [0.0, 1.0, 0.0], [0, 0, -1.0], [0, 2.0, -2.0], 0.0
    )
    np.testing.assert_allclose(obs[6:9], [1.0, 0.0, 0.0], atol=1e-12)  # u forward
    np.testing.assert_allclose(obs[9:12], [2.0, 0.0, -1.0], atol=1e-12)
    assert obs[2] == pytest.approx(np.pi / 2)
    vel = observe("velocity", euler, np.zeros(3), [0.0, 1.0, 0.2], [0, 0, 0], [0.0, 1.5, 0.0], 0.0)
    np.testing.assert_allclose(vel[8:12], [0.2, 0.5, 0.0, -0.2], atol=1e-12)


def test_controller_file_round_trip() -> None:
    f = _file()
    back = parse_controller_file(f.dumps(), "coax")
    np.testing.assert_array_equal(back.networks["waypoint"].genome, f.networks["waypoint"].genome)
    assert back.provenance == {"model": "m.json"} and back.airframe == "coax"


def _mutated(change) -> str:
    doc = _file().to_json()
    change(doc)
    return json.dumps(doc)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(airframe="xcell"), "designed for airframe 'xcell'"),
        (lambda d: d.update(version=2), "version 2"),
        (lambda d: d.update(format="other"), "not a controller file"),
        (lambda d: d.update(collective_span=COLLECTIVE_SPAN * 2), "expects"),
        (lambda d: d.update(networks={}), "no networks"),
        (lambda d: d["networks"].update(hover=d["networks"]["waypoint"]), "unknown task"),
        (lambda d: d["networks"]["waypoint"]["weights"].pop(), "wrong layout"),
        (lambda d: d["networks"]["waypoint"]["layout"].update(hidden=4), "wrong layout"),
        (
            lambda d: d["networks"]["waypoint"]["layout"]["modules"]["yaw"]["inputs"].reverse(),
            "wrong layout",
        ),
        (lambda d: d["networks"]["waypoint"]["weights"].__setitem__(0, None), "wrong layout"),
    ],
)
def test_every_bad_controller_file_is_refused(change, message: str) -> None:
    with pytest.raises(ControllerFileError, match=message):
        parse_controller_file(_mutated(change), "coax")


def test_not_json_is_refused() -> None:
    with pytest.raises(ControllerFileError, match="not JSON"):
        parse_controller_file("{", "coax")


def _nav(yaw: float = 0.3) -> NavState:
    return NavState(
        t_us=1_000_000,
        pos_ned_m=np.array([0.0, 0.0, -1.5]),
        vel_ned_mps=np.zeros(3),
        q_ned_frd=quat_from_euler(0.0, 0.0, yaw),
        euler_rad=np.array([0.0, 0.0, yaw]),
        omega_frd_radps=np.zeros(3),
    )


def test_controller_flies_positions_by_network_and_the_rest_by_the_baseline() -> None:
    params = ParamRegistry(CONTROL_PARAMS)
    ctl = NeuralController(_file(), params, CascadedPid(params))
    ctl.update(Setpoint(pos_ned_m=np.array([1.0, 0.0, -1.5])), _nav(), 0.01)
    assert ctl.active_task == "waypoint"
    # Velocity setpoints: this file has no velocity network, the baseline flies them.
    ctl.update(Setpoint(vel_ned_mps=np.array([0.3, 0.0, 0.0])), _nav(), 0.01)
    assert ctl.active_task is None
    # Altitude-only (NaN components) and stick setpoints stay with the baseline too.
    ctl.update(Setpoint(pos_ned_m=np.array([np.nan, np.nan, -1.5])), _nav(), 0.01)
    assert ctl.active_task is None
    demand = ctl.update(Setpoint(idle=True), _nav(), 0.01)
    assert demand.collective == 0.0 and ctl.active_task is None


def test_a_batch_of_vehicles_is_each_row_flown_as_alone() -> None:
    """N rows of one file: the network rows equal the network's own call, the others the
    baseline's, and low rows stay with the baseline."""
    params = ParamRegistry(CONTROL_PARAMS)
    cf = _file()
    ctl = NeuralController(cf, params, CascadedPid(params, 3))
    navs = [_nav(0.3), _nav(-1.0), _nav(0.0)]
    navs[2] = replace(navs[2], pos_ned_m=np.array([0.0, 0.0, -0.2]))
    goal = np.array([1.0, 0.5, -1.5])
    sps = [
        Setpoint(pos_ned_m=goal, yaw_rad=0.2),
        Setpoint(pos_ned_m=goal),
        Setpoint(pos_ned_m=goal),
    ]
    out = ctl.update_batch(SetpointBatch.of(sps), NavBatch.of(navs), 0.01)
    net = cf.networks["waypoint"]
    for row, yaw_ref in ((0, 0.2), (1, -1.0)):  # the setpoint's heading, else the held one
        n = navs[row]
        obs = observe("waypoint", n.euler_rad, n.omega_frd_radps, n.vel_ned_mps, n.pos_ned_m,
                      goal, yaw_ref)  # fmt: skip
        expect = net.demand(obs)
        got = out.row(row)
        np.testing.assert_allclose(
            [got.collective, got.yaw, got.roll_cyclic, got.pitch_cyclic], expect, rtol=1e-12
        )
    alone = CascadedPid(params).update(sps[2], navs[2], 0.01)
    assert out.row(2) == alone  # 0.2 m up: the baseline flies it


def test_the_vehicle_flies_a_controller_file_and_refuses_a_wrong_one(tmp_path) -> None:
    from autopilot.vehicle import Vehicle, VehicleConfig
    from sitl.scenario import parse_scenario

    good = tmp_path / "controller.json"
    good.write_text(_file().dumps())
    vehicle = Vehicle(VehicleConfig(sysid=1, controller_path=good))
    assert isinstance(vehicle.controller, NeuralController) and vehicle.controller_error is None
    for bad_text, reason in (
        (_mutated(lambda d: d.update(airframe="xcell")), "airframe 'xcell'"),
        (_mutated(lambda d: d["networks"]["waypoint"]["weights"].pop()), "wrong layout"),
    ):
        bad = tmp_path / "bad.json"
        bad.write_text(bad_text)
        refused = Vehicle(VehicleConfig(sysid=1, controller_path=bad))
        assert isinstance(refused.controller, CascadedPid)
        assert refused.controller_error is not None and reason in refused.controller_error
    missing = Vehicle(VehicleConfig(sysid=1, controller_path=tmp_path / "none.json"))
    assert isinstance(missing.controller, CascadedPid) and "refused" in str(
        missing.controller_error
    )
    # A scenario names a vehicle's controller file relative to itself.
    scen = tmp_path / "s.toml"
    scen.write_text('[[vehicle]]\ncontroller = "controller.json"\n[[vehicle]]\n')
    s = parse_scenario(scen.read_text(), str(scen))
    assert s.vehicles[0].controller == str(good) and s.vehicles[1].controller is None
