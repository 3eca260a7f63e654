"""One PID axis with a filtered derivative, integrator limits and conditional integration."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(slots=True)
class PidGains:
    """kp, ki (per second), kd (seconds) in units of output per unit error; i_limit bounds the
    integrator's contribution to the output (output units); d_cutoff_hz is the corner of the
    first-order low-pass on the derivative (0: unfiltered)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    i_limit: float = 0.0
    d_cutoff_hz: float = 0.0


class PidAxis:
    """u = kp*e + I + kd*D, with I = integral of ki*e clamped to +-i_limit.

    D is the low-passed derivative of the error, or, when the caller passes the measurement, of
    minus the measurement (derivative on measurement: no kick when the setpoint steps).
    Anti-windup: the integrator does not integrate further in the direction the output was last
    reported saturated.
    """

    def __init__(self, gains: PidGains) -> None:
        self.gains = gains
        self.integral = 0.0
        self._prev: float | None = None
        self._deriv = 0.0
        self._saturated = 0

    def reset(self) -> None:
        self.integral = 0.0
        self._prev = None
        self._deriv = 0.0
        self._saturated = 0

    def report_saturation(self, sign: int) -> None:
        """The output this axis fed was clipped: +1 high, -1 low, 0 not clipped."""
        self._saturated = sign

    def update(self, error: float, dt_s: float, measurement: float | None = None) -> float:
        g = self.gains
        signal = error if measurement is None else -measurement
        if self._prev is not None and g.kd != 0.0:
            raw = (signal - self._prev) / dt_s
            if g.d_cutoff_hz > 0.0:
                alpha = 1.0 - math.exp(-2.0 * math.pi * g.d_cutoff_hz * dt_s)
                self._deriv += alpha * (raw - self._deriv)
            else:
                self._deriv = raw
        self._prev = signal
        step = g.ki * error * dt_s
        if not (self._saturated > 0 and step > 0.0) and not (self._saturated < 0 and step < 0.0):
            self.integral = min(max(self.integral + step, -g.i_limit), g.i_limit)
        return g.kp * error + self.integral + g.kd * self._deriv
