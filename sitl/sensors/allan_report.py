"""Allan deviation of a simulated static IMU recording against the preset's settings.

    python -m sitl.sensors.allan_report --preset mpu6000 --hours 30 --plot allan.png

Prints the noise density N and random walk K fitted from the recording beside the configured
ones (what tests/unit/test_sensors_noise.py asserts), and optionally plots the Allan deviation
with the model curves.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from sitl.sensors.allan import fit_white_and_random_walk, overlapping_allan_variance
from sitl.sensors.imu import ImuConfig
from sitl.sensors.noise import TriadNoise, TriadNoiseConfig


def measure(
    config: TriadNoiseConfig, hours: float, rate_hz: float, seed: int
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(tau_s, Allan deviation pooled over three axes, fitted N, fitted K) of a static record."""
    dt_s = 1.0 / rate_hz
    n = int(hours * 3600.0 * rate_hz)
    y = TriadNoise(config, np.random.default_rng(seed)).apply(np.zeros((n, 3)), dt_s)
    m = np.unique(np.logspace(0, math.log10(n / 10), 40).astype(int))
    avar = overlapping_allan_variance(y, dt_s, m).mean(axis=1)
    density, walk = fit_white_and_random_walk(m * dt_s, avar)
    return m * dt_s, np.sqrt(avar), density, walk


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="mpu6000", choices=["mpu6000", "memsense"])
    parser.add_argument("--hours", type=float, default=30.0)
    parser.add_argument("--rate-hz", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--plot", help="write a PNG of the Allan deviations here")
    args = parser.parse_args(argv)
    imu = ImuConfig.preset(args.preset)
    curves = []
    for name, cfg, unit in (("gyro", imu.gyro, "rad/s"), ("accel", imu.accel, "m/s^2")):
        tau, adev, density, walk = measure(cfg, args.hours, args.rate_hz, args.seed)
        curves.append((name, cfg, unit, tau, adev))
        print(
            f"{args.preset} {name}: N = {density:.4g} {unit}/sqrt(Hz) (set {cfg.noise_density:.4g},"
            f" ratio {density / cfg.noise_density:.3f}); K = {walk:.4g} {unit}/s/sqrt(Hz) (set "
            f"{cfg.random_walk:.4g}, ratio {walk / cfg.random_walk:.3f})"
        )
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, (name, cfg, unit, tau, adev) in zip(axes, curves, strict=True):
            model = np.sqrt(cfg.noise_density**2 / tau + cfg.random_walk**2 * tau / 3.0)
            ax.loglog(tau, adev, "o", ms=3, label="simulated recording")
            ax.loglog(tau, model, "-", label="N/sqrt(tau) + K sqrt(tau/3), as set")
            ax.set(title=f"{args.preset} {name}", xlabel="tau [s]", ylabel=f"Allan dev. [{unit}]")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
