"""Excitation for identification flights: per-axis doublets, chirps and multisines added to the
baseline controller's demands while it holds the vehicle near hover (the way the paper's pilot
flew manual with yaw stabilisation).

`ExcitationPlan` is pure: demand offsets (4,) at a time t_s, in DEMAND_NAMES order. The plan is
a sequence of windows, one axis at a time (doublet, then chirp), then all four axes at once with
independent multisines; each window starts and ends at zero.

`ExcitingController` puts the plan on the controller seam, between the baseline controller and
the mixer: the controller's demand plus the excitation goes to the airframe's mixer, and the
mixer's saturation flags go back to the controller's anti-windup. The vehicle's flight log
records the actuators the mixer produced, from which design.mixer_inverse recovers the demand
the airframe really got (after the mixer's clipping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.batch import NavBatch, SetpointBatch
from autopilot.control.controller import Controller, ControllerBase
from autopilot.control.demand import DemandBatch, Saturation
from design.model import DEMAND_NAMES

# Amplitudes per axis (collective as a fraction of hover thrust, yaw differential, cyclics as
# fractions of full tilt): big enough to stand well above the hold's own corrections, small
# enough that the hold keeps the vehicle inside the arena.
DEFAULT_AMPLITUDE = (0.1, 0.1, 0.4, 0.4)


@dataclass(frozen=True)
class ExcitationPlan:
    start_s: float
    axis_window_s: float = 12.0
    joint_window_s: float = 30.0
    amplitude: tuple[float, float, float, float] = DEFAULT_AMPLITUDE
    seed: int = 0

    @property
    def end_s(self) -> float:
        return self.start_s + 4 * self.axis_window_s + self.joint_window_s

    def _multisine(self, axis: int, t: float) -> float:
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, axis, 0x5E]))
        # Interleaved tones per axis (0.15 .. 3 Hz) so the four axes stay uncorrelated.
        freqs = np.geomspace(0.15, 3.0, 24)[axis::4]
        phases = rng.uniform(0.0, 2.0 * math.pi, len(freqs))
        value = np.sum(np.sin(2.0 * math.pi * freqs * t + phases)) / math.sqrt(len(freqs) / 2.0)
        return float(value)

    def offset(self, t_s: float) -> np.ndarray:
        """Demand offsets (4,) at t_s (zero outside the plan)."""
        out = np.zeros(4)
        t = t_s - self.start_s
        if t < 0.0 or t_s >= self.end_s:
            return out
        w = self.axis_window_s
        if t < 4 * w:
            axis, local = int(t // w), t % w
            amp = self.amplitude[axis]
            if local < 2.0:  # doublet: +1 for 0.5 s, -1 for 0.5 s, then rest
                out[axis] = amp * (1.0 if local < 0.5 else -1.0 if local < 1.0 else 0.0)
            else:  # chirp 0.1 -> 3 Hz over the rest of the window, faded in and out
                span = w - 2.0
                tau = local - 2.0
                f0, f1 = 0.1, 3.0
                phase = 2.0 * math.pi * (f0 * tau + 0.5 * (f1 - f0) / span * tau * tau)
                fade = min(1.0, tau / 0.5, (span - tau) / 0.5)
                out[axis] = amp * fade * math.sin(phase)
            return out
        local = t - 4 * w
        fade = min(1.0, local / 1.0, (self.joint_window_s - local) / 1.0)
        for axis in range(4):
            out[axis] = 0.5 * self.amplitude[axis] * fade * self._multisine(axis, local)
        return out

    def describe(self) -> dict[str, object]:
        return {
            "start_s": self.start_s,
            "end_s": self.end_s,
            "axis_windows": [
                {"axis": DEMAND_NAMES[i], "from_s": self.start_s + i * self.axis_window_s}
                for i in range(4)
            ],
            "joint_multisine_from_s": self.start_s + 4 * self.axis_window_s,
            "amplitude": list(self.amplitude),
            "seed": self.seed,
        }


class ExcitingController(ControllerBase):
    """The excitation stage on the controller seam: the inner (baseline) controller's demands
    plus the plan's offsets at each step's vehicle time, before the airframe's mixer
    (controller -> excitation -> mixer). What the flight log records as the demand is this
    stage's output; the mixer's clipping goes back to the inner controller."""

    def __init__(self, inner: Controller, plan: ExcitationPlan) -> None:
        self.inner = inner
        self.plan = plan
        self.n = inner.n
        self._t0_us: int | None = None

    def start(self, t_us: int) -> None:
        """The plan's time 0 is vehicle time t_us (until then nothing is added)."""
        self._t0_us = t_us

    def reset(self, rows: np.ndarray | None = None) -> None:
        self.inner.reset(rows)

    def report_saturation(self, saturation: Saturation) -> None:
        self.inner.report_saturation(saturation)

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> DemandBatch:
        demand = self.inner.update_batch(setpoints, nav, dt_s)
        if self._t0_us is None:
            return demand
        off = np.stack([self.plan.offset((t - self._t0_us) * 1e-6) for t in nav.t_us])
        flying = ~setpoints.idle  # idle rows keep their motors stopped
        return DemandBatch(
            demand.collective + flying * off[:, 0],
            demand.yaw + flying * off[:, 1],
            demand.roll_cyclic + flying * off[:, 2],
            demand.pitch_cyclic + flying * off[:, 3],
        )
