"""2S LiPo battery: open-circuit voltage by state of charge, sag through the internal resistance
under the power drawn, depletion by the charge used, and the current and voltage sensors."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.sensors import validate

# A typical LiPo cell's rested voltage against state of charge (0..1), from the discharge curves
# hobby LiPo vendors publish; the knee below 10 % is what makes a pack "suddenly" empty.
_SOC = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
_CELL_OCV_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.98, 4.06, 4.20])


@dataclass(frozen=True, slots=True)
class BatteryConfig:
    """cells: LiPo cells in series (2S).
    capacity_ah: usable charge (state of charge 1 -> 0).
    internal_resistance_ohm: of the whole pack, wiring included.
    avionics_power_w: drawn besides the motors (SBC, IMU, radio).
    initial_soc: state of charge at power-on, 0..1.
    voltage_noise_v, current_noise_a: sensor noise per reading.
    rate_hz: readings per second, NaN between readings (None: every HAL frame).

    Defaults give about 16 min of hover at the CoaX's 36 W motor power (docs/reference.md: ~17 min).
    """

    cells: int = 2
    capacity_ah: float = 1.35
    internal_resistance_ohm: float = 0.05
    avionics_power_w: float = 1.5
    initial_soc: float = 1.0
    voltage_noise_v: float = 0.005
    current_noise_a: float = 0.02
    rate_hz: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.cells, int) or self.cells < 1:
            raise ValueError(f"BatteryConfig.cells must be a positive integer, got {self.cells!r}")
        validate.positive("BatteryConfig.capacity_ah", self.capacity_ah)
        validate.positive("BatteryConfig.internal_resistance_ohm", self.internal_resistance_ohm)
        validate.non_negative("BatteryConfig.avionics_power_w", self.avionics_power_w)
        validate.probability("BatteryConfig.initial_soc", self.initial_soc)
        validate.non_negative("BatteryConfig.voltage_noise_v", self.voltage_noise_v)
        validate.non_negative("BatteryConfig.current_noise_a", self.current_noise_a)
        if self.rate_hz is not None:
            validate.positive("BatteryConfig.rate_hz", self.rate_hz)


class BatteryModel:
    """The pack's state (charge used) and its sensors. step() advances it by one interval."""

    def __init__(self, config: BatteryConfig, rng: np.random.Generator):
        self.config = config
        self._rng = rng
        self.soc = config.initial_soc
        self.charge_used_ah = 0.0
        self.current_a = 0.0
        self.voltage_v = self.open_circuit_v()

    def open_circuit_v(self) -> float:
        return self.config.cells * float(np.interp(self.soc, _SOC, _CELL_OCV_V))

    def step(self, motor_power_w: float, dt_s: float) -> None:
        """Draw motor_power_w (plus the avionics) for dt_s seconds.

        The current solves P = I * (V_oc - I * R) — a constant-power load on a Thevenin source —
        so the current rises as the pack sags; beyond the pack's maximum power V_oc^2 / (4 R) the
        load gets that maximum (current V_oc / (2 R)).
        """
        p = validate.non_negative("motor_power_w", motor_power_w) + self.config.avionics_power_w
        dt = validate.non_negative("dt_s", dt_s)
        r = self.config.internal_resistance_ohm
        v_oc = self.open_circuit_v()
        disc = v_oc * v_oc - 4.0 * r * p
        current = (v_oc - math.sqrt(disc)) / (2.0 * r) if disc > 0.0 else v_oc / (2.0 * r)
        self.current_a = current
        self.voltage_v = v_oc - current * r
        self.charge_used_ah += current * dt / 3600.0
        self.soc = max(self.config.initial_soc - self.charge_used_ah / self.config.capacity_ah, 0.0)

    @property
    def depleted(self) -> bool:
        return self.soc <= 0.0

    def read(self) -> tuple[float, float]:
        """(voltage_v, current_a) as the power board's sensors measure them."""
        cfg = self.config
        dv, di = (float(x) for x in self._rng.standard_normal(2))
        return (
            self.voltage_v + dv * cfg.voltage_noise_v,
            self.current_a + di * cfg.current_noise_a,
        )
