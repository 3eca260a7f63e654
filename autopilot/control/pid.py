"""PID axes with a filtered derivative, integrator limits and conditional integration, K axes for
each of N rows (state of shape (N, K)).

u = kp*e + I + kd*D, with I = the integral of ki*e clamped to +-i_limit. D is the low-passed
derivative of minus the measurement (derivative on measurement: no kick when the setpoint steps).
Anti-windup: an axis does not integrate further in the direction its output was last reported
saturated. An axis whose loop is open in a step is reset.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.elementwise import Ops, Value, columns, store


class PidGains:
    """Per row and axis, shape (N, K): kp, ki (per second), kd (seconds) in output units per
    unit error; i_limit bounds the integrator's contribution to the output; d_cutoff_hz the
    corner of the first-order low-pass on the derivative (0: unfiltered). Kept as components
    in the form the kernels take (see autopilot.control.elementwise)."""

    def __init__(
        self,
        ops: Ops,
        kp: np.ndarray,
        ki: np.ndarray,
        kd: np.ndarray,
        i_limit: np.ndarray,
        d_cutoff_hz: np.ndarray,
    ) -> None:
        self.kp, self.ki, self.kd = columns(kp, ops), columns(ki, ops), columns(kd, ops)
        self.i_limit = columns(i_limit, ops)
        self.neg_i_limit = columns(-i_limit, ops)
        self.neg_corner_radps = columns(-2.0 * math.pi * d_cutoff_hz, ops)
        self.filtered = columns(d_cutoff_hz > 0.0, ops)
        self.no_d = columns(kd == 0.0, ops)
        self.has_d = [bool((kd[:, k] != 0.0).any()) for k in range(kd.shape[1])]


def pid_axis(
    ops: Ops,
    g: PidGains,
    k: int,
    error: Value,
    dt_s: Value,
    measurement: Value,
    integral: Value,
    prev: Value,
    deriv: Value,
    saturated: Value,
) -> tuple[Value, Value, Value, Value]:
    """One step of axis k: (output, integral, prev, deriv) after it. prev: the last -measurement
    (NaN before the first); saturated: the last reported clip (+1, -1, 0)."""
    signal = -measurement
    if g.has_d[k]:
        raw = (signal - prev) / dt_s
        alpha = 1.0 - ops.exp(g.neg_corner_radps[k] * dt_s)
        filtered = ops.where(g.filtered[k], deriv + alpha * (raw - deriv), raw)
        # No derivative before the first measurement, nor where kd is 0.
        deriv = ops.where(ops.isnan(prev) | g.no_d[k], deriv, filtered)
    step = g.ki[k] * error * dt_s
    limited = ops.minimum(ops.maximum(integral + step, g.neg_i_limit[k]), g.i_limit[k])
    # Integrate unless that pushes further into the reported saturation.
    integral = ops.where(saturated * step > 0.0, integral, limited)
    return g.kp[k] * error + integral + g.kd[k] * deriv, integral, signal, deriv


class PidBank:
    """K PID axes for each of N rows."""

    def __init__(self, n: int, k: int) -> None:
        self.integral = np.zeros((n, k))
        self.prev = np.full((n, k), np.nan)  # the last -measurement; NaN: none yet
        self.deriv = np.zeros((n, k))
        self.saturated = np.zeros((n, k), dtype=np.int8)

    def reset(self, rows: np.ndarray | None = None) -> None:
        sel = slice(None) if rows is None else rows
        self.integral[sel] = 0.0
        self.prev[sel] = np.nan
        self.deriv[sel] = 0.0
        self.saturated[sel] = 0

    def update(
        self,
        ops: Ops,
        g: PidGains,
        errors: list[Value],
        dt_s: Value,
        measurements: list[Value],
        closed: list[Value] | None = None,
    ) -> list[Value]:
        """The outputs of every axis for its error and measurement; closed[k]: where axis k's
        loop is closed (elsewhere it is reset and gives 0)."""
        state = [columns(a, ops) for a in (self.integral, self.prev, self.deriv, self.saturated)]
        outputs, new_state = [], []
        for k, (error, measurement) in enumerate(zip(errors, measurements, strict=True)):
            out, integral, prev, deriv = pid_axis(
                ops, g, k, error, dt_s, measurement, *(s[k] for s in state)
            )
            if closed is not None:
                on = closed[k]
                out = ops.where(on, out, 0.0)
                integral, prev, deriv = (
                    ops.where(on, integral, 0.0),
                    ops.where(on, prev, math.nan),
                    ops.where(on, deriv, 0.0),
                )
                state[3][k] = ops.where(on, state[3][k], 0)
            outputs.append(out)
            new_state.append((integral, prev, deriv))
        for j, a in enumerate((self.integral, self.prev, self.deriv)):
            store(a, [axis[j] for axis in new_state], ops)
        if closed is not None:
            store(self.saturated, state[3], ops)
        return outputs
