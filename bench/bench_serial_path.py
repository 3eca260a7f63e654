"""How many HAL frames per second the serial path sustains, against the SITL UDP HAL, side by
side in one run.

Both paths carry the same sensor frames from the world's Lockstep to an autopilot stand-in in its
own process, which answers each with an actuator frame through the autopilot's real HAL client:

  udp      UdpLockstep -> UDP datagram -> UdpLockstepHal (the SITL path; the baseline)
  serial   FirmwareLockstep -> board link -> the firmware host build (samples, encodes, watchdog)
           -> pty -> SerialHal, and back: PWM out of the firmware into the world

Prints the median of --trials runs of --frames frames each, the ratio to UDP, and what a real
921600-baud UART would allow for the firmware's burst size. Not a test: it reports speed.

    .venv/bin/python bench/bench_serial_path.py [--frames 2000] [--trials 5]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import select
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import dialect
from autopilot.hal.codec import encode_sensor_frame
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.hal.serial_link import SerialHal
from autopilot.hal.udp_lockstep import UdpLockstepHal
from sitl.firmware_link import FirmwareLockstep, build_firmware
from sitl.lockstep import HAL_COMPONENT, Lockstep, UdpLockstep
from ultraswarm.sitl_process import free_udp_port

BAUD = 921_600


def answer_forever(spec: str, ready: mp.synchronize.Event) -> None:
    """The autopilot stand-in: every frame answered at once through the real HAL client."""
    if spec.startswith("serial:"):
        hal: SerialHal | UdpLockstepHal = SerialHal(spec.removeprefix("serial:"), BAUD, sysid=1)
    else:
        hal = UdpLockstepHal("127.0.0.1", int(spec.removeprefix("udp:")), sysid=1)
    ready.set()
    while True:
        if select.select([hal], [], [], 1.0)[0]:
            for f in hal.read_frames():
                hal.send(ActuatorFrame(f.t_us, 0.55, 0.56, 0.1, -0.1, True))


def frame(k: int) -> SensorFrame:
    return SensorFrame(
        10_000 * k, k, np.array([0.01, -0.02, 0.03]), np.array([0.1, 0.2, -9.8]),
        mag_frd_gauss=np.array([0.2, 0.0, 0.4]) if k % 2 else None,
        sonar_range_m=1.2 if k % 5 == 0 else None, rotor_speed_radps=(210.0, 230.0),
        battery_voltage_v=7.9, battery_current_a=2.0,
    )  # fmt: skip


def run(link: Lockstep, frames: int, first: int) -> float:
    link.exchange({1: frame(first)})  # startup, not timed
    start = time.perf_counter()
    for k in range(first + 1, first + 1 + frames):
        link.exchange({1: frame(k)})
    return frames / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--trials", type=int, default=5)
    args = parser.parse_args()
    exe = build_firmware()
    fork = mp.get_context("fork")
    results: dict[str, list[float]] = {"udp": [], "serial": []}
    for trial in range(args.trials):
        for path in ("udp", "serial"):
            ready = fork.Event()
            if path == "udp":
                port = free_udp_port()
                link: Lockstep = UdpLockstep({1: port}, {1: free_udp_port()})
                spec = f"udp:{port}"
            else:
                firmware = FirmwareLockstep({1: free_udp_port()}, exe=exe)
                link, spec = firmware, f"serial:{firmware.uart_paths[1]}"
            peer = fork.Process(target=answer_forever, args=(spec, ready), daemon=True)
            peer.start()
            ready.wait(10)
            try:
                results[path].append(run(link, args.frames, 1 + trial * (args.frames + 1)))
            finally:
                peer.terminate()
                peer.join()
                link.close()
    burst = len(encode_sensor_frame(dialect.codec(1, HAL_COMPONENT), frame(5)))
    uart_fps = BAUD / 10 / (burst + 0)  # 8N1: 10 bits a byte; the answer travels the other wire
    udp, serial = (statistics.median(results[p]) for p in ("udp", "serial"))
    print(f"{args.frames} frames x {args.trials} trials, median frames/s (round trips)")
    print(f"  udp HAL (baseline)        {udp:8.0f}")
    print(f"  serial via firmware + pty {serial:8.0f}   ratio to udp {serial / udp:.2f}")
    print(f"  a {BAUD}-baud UART carries at most {uart_fps:.0f} bursts/s of {burst} B (the "
          f"vehicle runs 100)")  # fmt: skip


if __name__ == "__main__":
    main()
