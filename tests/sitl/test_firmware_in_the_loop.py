"""A stalled autopilot in the serial path: the world flies an autopilot process through the MCU
firmware's host build (pty, serial HAL), the autopilot is stopped (SIGSTOP) in a hover, the
world keeps the simulated clock going and the firmware's watchdog holds, then cuts, on its
documented times; the autopilot continues (SIGCONT) and the link comes back."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from gcs.fleet import Fleet
from sitl.firmware_link import OUTPUT_CUT, OUTPUT_HOLD, OUTPUT_NORMAL, PWM, FirmwareLockstep
from sitl.runner import run_lockstep
from sitl.scenario import load_scenario
from sitl.world import World
from ultraswarm.pilot import Pilot
from ultraswarm.sitl_process import free_udp_port

pytestmark = pytest.mark.sitl
HOLD_US, CUT_US = PWM["MCU_WATCHDOG_HOLD_US"], PWM["MCU_WATCHDOG_CUT_US"]


def test_watchdog_acts_on_a_stalled_autopilot_and_the_link_recovers(tmp_path: Path) -> None:
    scenario = load_scenario("hover_serial")
    mav_port = free_udp_port()
    # A silent autopilot costs 0.2 s of wall time per frame, then the world steps on.
    link = FirmwareLockstep({1: mav_port}, timeout_s=0.2, resend_s=0.1, tolerate_silence=True)
    fleet = Fleet(["udpin:127.0.0.1:0"], heartbeat_hz=5.0)
    cmd = [sys.executable, "-m", "autopilot.cli", "--sysid", "1", "--hal",
           f"serial:{link.uart_paths[1]}", "--mavlink-port", str(mav_port), "--gcs",
           f"127.0.0.1:{fleet.links[0].local_port}"]  # fmt: skip
    log = (tmp_path / "autopilot.out").open("w")
    autopilot = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    world = World(scenario, tmp_path / "sitl")
    states: list[tuple[int, int, bool]] = []  # (t_us, firmware output state, frame answered)
    stop = threading.Event()

    def on_frame(_w: World) -> None:
        out = link.boards[1].last
        if out is not None:
            states.append((out.t_us, out.state, out.answered))

    runner = threading.Thread(
        target=run_lockstep,
        args=(world, link),
        kwargs={"should_stop": lambda _w: stop.is_set(), "on_frame": on_frame},
        daemon=True,
    )
    try:
        with fleet:
            runner.start()
            assert fleet.wait_for_vehicles(1, 60.0) == [1]
            pilot = Pilot(fleet, [1], say=lambda _text: None)
            pilot.fly([{"do": "arm"}, {"do": "takeoff", "alt_m": 1.5}, {"do": "hold", "sim_s": 2}])
            n_before = len(states)
            os.kill(autopilot.pid, signal.SIGSTOP)
            while len(states) < n_before + 70:  # 0.7 s of simulated stall
                runner.join(0.2)
                assert runner.is_alive()
            os.kill(autopilot.pid, signal.SIGCONT)
            while len(states) < n_before + 170:
                runner.join(0.2)
                assert runner.is_alive()
    finally:
        stop.set()
        runner.join(30)
        link.close()
        autopilot.terminate()
        autopilot.wait(10)
        log.close()
        world.close()
    stalled = states[n_before:]
    last_answered = max(t for t, _s, a in states[: n_before + 5] if a)
    hold_at = min(t for t, s, _a in stalled if s == OUTPUT_HOLD)
    cut_at = min(t for t, s, _a in stalled if s == OUTPUT_CUT)
    frame_us = round(1e6 / scenario.frame_hz)
    assert last_answered + HOLD_US < hold_at <= last_answered + HOLD_US + frame_us
    assert last_answered + CUT_US < cut_at <= last_answered + CUT_US + frame_us
    # Back: the autopilot answers again and the firmware flies normally (it re-arms at once, as
    # an autopilot whose link dropped commands, so the outputs are normal again).
    resumed = [s for t, s, a in stalled if t > cut_at and a]
    assert resumed and resumed[-1] == OUTPUT_NORMAL
    hold_ms, cut_ms = (hold_at - last_answered) / 1000, (cut_at - last_answered) / 1000
    print(f"\nstall: hold after {hold_ms:.0f} ms, cut after {cut_ms:.0f} ms sim; "
          f"{len(resumed)} frames answered again")  # fmt: skip
