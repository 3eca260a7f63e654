"""Autopilots stepped in-process through the public step API (batch regression and design runs):
a take-off and hover commanded over MAVLink bytes, and the whole closed loop reproducible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dialect
from autopilot.vehicle import Vehicle, VehicleConfig
from dialect import mavlink
from sitl.lockstep import InProcessLockstep
from sitl.scenario import load_scenario
from sitl.truth_log import read_truth_log
from sitl.world import World

pytestmark = pytest.mark.sitl

GCS = "gcs"


def _fly(log_dir: Path, sim_s: float = 16.0) -> tuple[dict[int, dict[str, np.ndarray]], list[str]]:
    world = World(load_scenario("hover"), log_dir)
    vehicle = Vehicle(VehicleConfig(sysid=1))
    link = InProcessLockstep({1: vehicle})
    gcs, parser = dialect.codec(246, 191), dialect.codec(0, 0)
    texts: list[str] = []
    armed = takeoff_sent = False

    def send(msg: mavlink.MAVLink_message) -> None:
        vehicle.receive_mavlink(msg.pack(gcs), GCS)

    frames = int(sim_s * world.scenario.frame_hz)
    for k in range(frames):
        link.send_mavlink(world.relay_packets())
        world.advance(link.exchange(world.sense()))
        for _peer, data in vehicle.take_outgoing():
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "STATUSTEXT":
                    texts.append(m.text)
                elif m.get_type() == "HEARTBEAT":
                    armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if k % 100 == 0:  # 1 Hz of sim time
            send(
                gcs.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS,
                    mavlink.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink.MAV_STATE_ACTIVE,
                )
            )
            if not armed:
                send(
                    gcs.command_long_encode(
                        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
                    )
                )
        if armed and not takeoff_sent:
            send(
                gcs.command_long_encode(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 1.5)
            )
            takeoff_sent = True
    world.close()
    return read_truth_log(log_dir)[1], texts


def test_take_off_and_hover_in_process(tmp_path: Path) -> None:
    runs, texts = _fly(tmp_path)
    run = runs[1]
    t = run["t_us"] / 1e6
    home_d = run["d"][0]
    hover = t > 12.0
    alt = home_d - run["d"][hover]
    assert "Takeoff complete" in texts
    assert np.all(np.abs(alt - 1.5) < 0.1), f"altitude {alt.min():.3f}..{alt.max():.3f} m"
    assert np.all(np.hypot(run["n"][hover], run["e"][hover]) < 0.1)


def test_closed_loop_runs_are_bit_identical(tmp_path: Path) -> None:
    a, _ = _fly(tmp_path / "a", sim_s=6.0)
    b, _ = _fly(tmp_path / "b", sim_s=6.0)
    for column in a[1]:
        assert np.array_equal(a[1][column], b[1][column]), column
