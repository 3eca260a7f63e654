"""`ultraswarm sitl --in-process` against process mode: the same seeded flight, bit for bit.

Two vehicles of the shipped hover scenario are armed and sent up over MAVLink. So that the GCS's
timing is the same in both modes, the ground station is scripted on simulated time
(sitl.scripted_gcs): its messages travel the lockstep's MAVLink path (the relay's), which in
either mode reaches a vehicle before its next HAL frame. In-process, the frames are carried as
the HAL link carries them (autopilot.hal.codec: float32, sonar in whole centimetres); then the
truth log and every vehicle's flight logs are identical. Without that (InProcessLockstep's
default, float64 frames) the flights differ from the first commands the motors get, at
take-off: the estimates come from sensor values the wire would have rounded to float32. That is
where and why.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sitl.launcher import Sitl, SitlConfig
from sitl.scenario import load_scenario
from sitl.scripted_gcs import ScriptedTakeoff
from sitl.truth_log import read_truth_log
from sitl.world import World
from ultraswarm.sitl_process import free_port_block, free_udp_port

pytestmark = pytest.mark.sitl

SIM_S = 7.0
ground_station = ScriptedTakeoff(alt_m=1.5)


def fly(log_dir: Path, in_process: bool) -> Path:
    scenario = load_scenario("hover").with_vehicles(2)
    config = SitlConfig(
        scenario=replace(scenario, seed=3),
        gcs_ports=(free_udp_port(), free_udp_port()),
        speed=None,
        log_dir=log_dir,
        hal_port_base=free_port_block(2),
        mavlink_port_base=free_port_block(2),
        until_s=SIM_S,
        in_process=in_process,
    )
    with Sitl(config) as sitl:
        result = sitl.run(on_frame=ground_station)
    assert result.crashes == []
    return log_dir


def test_in_process_flies_as_process_mode_bit_for_bit(tmp_path: Path) -> None:
    a = fly(tmp_path / "processes", in_process=False)
    b = fly(tmp_path / "in_process", in_process=True)
    _, runs = read_truth_log(b)
    for sysid, run in runs.items():
        climbed = run["d"][0] - run["d"][-1]
        assert climbed > 0.5, f"vehicle {sysid} did not take off ({climbed:.2f} m)"
    assert (a / "truth.bin").read_bytes() == (b / "truth.bin").read_bytes()
    for sysid in runs:
        logs_a = sorted((a / f"vehicle{sysid}").iterdir())
        logs_b = sorted((b / f"vehicle{sysid}").iterdir())
        assert [p.name for p in logs_a] == [p.name for p in logs_b] != []
        for pa, pb in zip(logs_a, logs_b, strict=True):
            assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_float64_frames_differ_where_the_wire_rounds(tmp_path: Path) -> None:
    """The reason the in-process SITL carries frames through the HAL codec."""
    from autopilot.vehicle import Vehicle, VehicleConfig
    from sitl.lockstep import InProcessLockstep
    from sitl.runner import run_lockstep

    def run(wire: bool) -> dict[str, np.ndarray]:
        world = World(replace(load_scenario("hover"), seed=3), tmp_path / str(wire))
        link = InProcessLockstep({1: Vehicle(VehicleConfig(1))}, wire=wire)
        run_lockstep(world, link, until_t_us=6_000_000, on_frame=lambda w: ground_station(w, link))
        world.close()
        return read_truth_log(tmp_path / str(wire))[1][1]

    exact, direct = run(True), run(False)
    differ = [np.flatnonzero(exact[c] != direct[c]) for c in exact]
    first = min(d[0] for d in differ if d.size)
    # Armed on the ground the motors stay stopped until the take-off: everything is the same
    # until the first commands, which come from estimates of float32 (or float64) sensor values.
    running = np.flatnonzero(exact["motor_upper"] > 0.0)
    assert running.size and first == running[0]
    assert exact["motor_upper"][first] != direct["motor_upper"][first]
    assert np.abs(exact["d"] - direct["d"]).max() < 1e-3  # a rounding, not a different flight
