"""The single-rotor mixer (the XCell-60 class, sitl/aircraft/xcell): collective, yaw and cyclic
demands -> main collective, tail collective and the two cyclic servos.

Channels (sitl/aircraft/xcell/README.md): motor_upper is the main rotor collective (thrust
170 N x command at the governed speed), motor_lower the tail rotor collective (0.5 = no tail
thrust, higher yaws the nose right), servo_roll / servo_pitch the cyclic (fractions of 8 deg).

- Collective: the main rotor's thrust is linear in its collective at the governed speed, so
  main = XC_HOVER_COL * collective.
- Yaw: the tail must cancel the main rotor's torque, Q = Q_profile + Q_induced with the induced
  part growing as T * v_i ~ T^1.5 (momentum theory); XC_TQ_PROFILE is the profile share of the
  hover torque. The tail trim follows the collective,
  tail_trim = 0.5 + (XC_TAIL_HOVER - 0.5) * (XC_TQ_PROFILE + (1 - XC_TQ_PROFILE) * collective^1.5),
  and the yaw demand adds to it: tail = tail_trim + 0.5 * yaw (yaw 1 = half the tail's range).
- Cyclic passes through.

Saturation priority: the collective is clipped first (main command 0..1), then the tail to
0..1 (flagged as yaw), servos on their own. Idle: collective 0, tail at its no-thrust middle,
servos centred (the governed rotor keeps turning while armed).
"""

from __future__ import annotations

import numpy as np

from autopilot.control.demand import DemandBatch
from autopilot.control.elementwise import column, ops_for
from autopilot.control.mixers.base import MixBatch, MixerBase, clip_flagged, mix_result
from autopilot.control.param_rows import ParamRows, Params
from autopilot.params import ParamGroup, ParamSpec

TAIL_NEUTRAL = 0.5  # the tail command of zero tail thrust

XCELL_MIXER_PARAMS = ParamGroup(
    ParamSpec("XC_HOVER_COL", 0.471, 0.05, 0.98, "norm", "Main collective command at hover trim"),
    ParamSpec("XC_TAIL_HOVER", 0.649, 0.0, 1.0, "norm", "Tail collective command at hover trim"),
    ParamSpec("XC_TQ_PROFILE", 0.66, 0.0, 1.0, "1", "Profile share of the hover rotor torque"),
)


class XCellMixer(MixerBase):
    """params: a Mapping holding XCELL_MIXER_PARAMS' names (one per row, or one for all n
    rows). The mapping is memoryless: no filter state."""

    def __init__(self, params: Params, n: int = 1) -> None:
        self.n = n
        self._ops = ops_for(n)
        self._params = ParamRows(params, [s.name for s in XCELL_MIXER_PARAMS], n, "XCellMixer")
        self._armed = np.ones(n, dtype=bool)

    def reset(self, rows: np.ndarray | None = None, rotors_stopped: bool = False) -> None:
        """No filter state to forget."""

    def mix_batch(
        self,
        t_us: np.ndarray,
        demand: DemandBatch,
        dt_s: float | np.ndarray = 0.0,
        idle: np.ndarray | None = None,
    ) -> MixBatch:
        ops, n = self._ops, self.n
        fields = (demand.collective, demand.yaw, demand.roll_cyclic, demand.pitch_cyclic)
        if not all(np.isfinite(v).all() for v in fields) or not np.isfinite(dt_s).all():
            raise ValueError(f"mixer demand and dt_s must be finite, got {demand}, {dt_s}")
        if demand.n != n:
            raise ValueError(f"{demand.n} demands for a mixer of {n} rows")
        p = {k: column(v, ops) for k, v in self._params.values().items()}
        collective, yaw, roll, pitch = (column(v, ops) for v in fields)
        stop = False if idle is None else column(idle, ops)
        if idle is not None:
            collective, yaw = ops.where(stop, 0.0, collective), ops.where(stop, 0.0, yaw)
        hover = p["XC_HOVER_COL"]
        main, t_sat = clip_flagged(ops, hover * collective, 0.0, 1.0)
        t = main / hover
        profile = p["XC_TQ_PROFILE"]
        torque = profile + (1.0 - profile) * t * ops.sqrt(t)  # relative to the hover torque
        trim = TAIL_NEUTRAL + (p["XC_TAIL_HOVER"] - TAIL_NEUTRAL) * torque
        if idle is not None:
            trim = ops.where(stop, TAIL_NEUTRAL, trim)
        # Yaw limited to what keeps the tail command in 0..1.
        y, y_sat = clip_flagged(ops, yaw, -2.0 * trim, 2.0 * (1.0 - trim))
        roll, roll_sat = clip_flagged(ops, roll, -1.0, 1.0)
        pitch, pitch_sat = clip_flagged(ops, pitch, -1.0, 1.0)
        flags = (t_sat, y_sat, roll_sat, pitch_sat)
        if idle is not None and ops.any(stop):
            roll, pitch = ops.where(stop, 0.0, roll), ops.where(stop, 0.0, pitch)
            flags = tuple(ops.where(stop, 0, f) for f in flags)
        tail = ops.minimum(ops.maximum(trim + 0.5 * y, 0.0), 1.0)
        return mix_result(ops, n, t_us, (main, tail, roll, pitch), self._armed, (t, y), flags)
