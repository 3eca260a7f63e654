"""The mixer stage: the controller's demands -> one airframe's actuator channels, N rows at once.

Every mixer maps the four demands (autopilot.control.demand) onto the HAL's four channels
(autopilot.hal.frames.ActuatorFrame: motor_upper, motor_lower, servo_roll, servo_pitch) and
reports, per demand, whether it had to clip it. `MixerBase` gives the single-vehicle calls as
views of the batch call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.control.demand import ControlDemand, DemandBatch, Saturation
from autopilot.control.elementwise import Ops, Value, as_column
from autopilot.hal.frames import ActuatorFrame


@dataclass(frozen=True, slots=True)
class MixerResult:
    """The clipped actuator frame and, per demand, how it was clipped (+1 high, -1 low, 0 not),
    with the collective and yaw actually applied."""

    frame: ActuatorFrame
    collective: float
    yaw: float
    collective_sat: int
    yaw_sat: int
    roll_sat: int
    pitch_sat: int


@dataclass(frozen=True, slots=True)
class MixBatch:
    """N actuator frames and how the demands were clipped.

    t_us (N,) int64; motor_upper, motor_lower (N,) 0..1; servo_roll, servo_pitch (N,) -1..1;
    armed (N,) bool (the HAL channels, autopilot.hal.frames.ActuatorFrame); collective, yaw (N,)
    the demands actually applied; saturation the clip flags.
    """

    t_us: np.ndarray
    motor_upper: np.ndarray
    motor_lower: np.ndarray
    servo_roll: np.ndarray
    servo_pitch: np.ndarray
    armed: np.ndarray
    collective: np.ndarray
    yaw: np.ndarray
    saturation: Saturation

    @property
    def n(self) -> int:
        return int(self.t_us.shape[0])

    def frame(self, i: int) -> ActuatorFrame:
        return ActuatorFrame(
            int(self.t_us[i]),
            float(self.motor_upper[i]),
            float(self.motor_lower[i]),
            float(self.servo_roll[i]),
            float(self.servo_pitch[i]),
            bool(self.armed[i]),
        )

    def frames(self) -> list[ActuatorFrame]:
        return [self.frame(i) for i in range(self.n)]

    def result(self, i: int) -> MixerResult:
        s = self.saturation
        return MixerResult(
            self.frame(i),
            float(self.collective[i]),
            float(self.yaw[i]),
            int(s.collective[i]),
            int(s.yaw[i]),
            int(s.roll[i]),
            int(s.pitch[i]),
        )


class Mixer(Protocol):
    @property
    def n(self) -> int: ...

    def reset(self, rows: np.ndarray | None = None, rotors_stopped: bool = False) -> None:
        """Forget the mixer's filter state of the masked rows (or all). rotors_stopped: the
        rotors are known to stand still; otherwise the next command is taken as settled."""

    def mix_batch(
        self,
        t_us: np.ndarray,
        demand: DemandBatch,
        dt_s: float | np.ndarray = 0.0,
        idle: np.ndarray | None = None,
    ) -> MixBatch:
        """Actuator frames (armed) for the demands at t_us (N,); dt_s (>= 0, scalar or (N,))
        since the previous call drives any filtering (0: none). Rows where the (N,) bool mask
        idle is set get the airframe's idle outputs (motors stopped) and their filters restart
        from standing rotors. ValueError, with nothing changed, on non-finite input."""

    def mix(self, t_us: int, demand: ControlDemand, dt_s: float = 0.0) -> MixerResult:
        """mix_batch for one vehicle."""

    def stopped(self, t_us: int) -> ActuatorFrame:
        """One vehicle's idle outputs (motors stopped, servos centred); filters restart from
        standing rotors."""


class MixerBase:
    """Single-vehicle views of a batch mixer."""

    n: int

    def mix_batch(
        self,
        t_us: np.ndarray,
        demand: DemandBatch,
        dt_s: float | np.ndarray = 0.0,
        idle: np.ndarray | None = None,
    ) -> MixBatch:
        raise NotImplementedError

    def _one(self) -> None:
        if self.n != 1:
            raise ValueError(f"a single mix steps one vehicle; this mixer has {self.n} rows")

    def mix(self, t_us: int, demand: ControlDemand, dt_s: float = 0.0) -> MixerResult:
        self._one()
        return self.mix_batch(
            np.array([t_us], dtype=np.int64), DemandBatch.of([demand]), dt_s
        ).result(0)

    def stopped(self, t_us: int) -> ActuatorFrame:
        self._one()
        idle = np.ones(1, dtype=bool)
        zero = DemandBatch.of([ControlDemand(0.0, 0.0, 0.0, 0.0)])
        return self.mix_batch(np.array([t_us], dtype=np.int64), zero, 0.0, idle).frame(0)


def clip_flagged(ops: Ops, x: Value, lo: Value, hi: Value) -> tuple[Value, Value]:
    """x limited to [lo, hi] (lo <= hi) and the flags: +1 clipped high, -1 low, 0 not."""
    value = ops.minimum(ops.maximum(x, lo), hi)
    return value, ops.sign(x - value)


def mix_result(
    ops: Ops,
    n: int,
    t_us: np.ndarray,
    channels: tuple[Value, Value, Value, Value],
    armed: np.ndarray,
    applied: tuple[Value, Value],
    flags: tuple[Value, Value, Value, Value],
) -> MixBatch:
    """A MixBatch from components (floats for one row, (N,) columns for a batch)."""
    motor_u, motor_l, servo_roll, servo_pitch = (as_column(v, n) for v in channels)
    collective, yaw = (as_column(v, n) for v in applied)
    sat = Saturation(*(as_column(f, n, np.int8) for f in flags))
    return MixBatch(
        np.asarray(t_us, dtype=np.int64), motor_u, motor_l, servo_roll, servo_pitch, armed,
        collective, yaw, sat,
    )  # fmt: skip
