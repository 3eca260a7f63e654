"""Per-airframe variations: no two simulated helicopters are identical.

A vehicle is the base JSBSim model plus one AirframeVariation, applied through the model's
`fcs/var/*` and payload point-mass properties (never through copies of the XML). The fields are
dimensionless scales (1 = nominal) and offsets in SI units, so the same variation means the same
kind of difference on every airframe; what each scale acts on is listed per model in
sitl/aircraft/<model>/README.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True, slots=True)
class AirframeVariation:
    """One airframe's deviations from the nominal model. AirframeVariation() is nominal.

    motor_scale_upper/lower: motor constant (coax: the rotor speed at full command, Omega_max).
    thrust_scale_upper/lower: thrust factor k_T of each rotor (blade pitch, twist, wear).
    torque_scale_upper/lower: drag-moment factor k_M of each rotor.
    servo_roll_offset, servo_pitch_offset: swashplate trim errors, fractions of full tilt
        (-1..1), added to the commanded servo positions.
    payload_kg: mass added to (or, negative, taken from) the nominal airframe, kg.
    cg_offset_frd_m: where that payload sits relative to the nominal CG, body FRD, metres; with a
        nonzero payload it moves the CG by payload/(mass+payload) of this offset.
    """

    motor_scale_upper: float = 1.0
    motor_scale_lower: float = 1.0
    thrust_scale_upper: float = 1.0
    thrust_scale_lower: float = 1.0
    torque_scale_upper: float = 1.0
    torque_scale_lower: float = 1.0
    servo_roll_offset: float = 0.0
    servo_pitch_offset: float = 0.0
    payload_kg: float = 0.0
    cg_offset_frd_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if f.name == "cg_offset_frd_m" and len(values) != 3:
                raise ValueError(f"cg_offset_frd_m must have 3 components, got {value!r}")
            for v in values:
                if not isinstance(v, int | float) or not math.isfinite(v):
                    raise ValueError(f"{f.name} must be finite numbers, got {value!r}")
            is_scale = f.name.endswith(("_scale_upper", "_scale_lower"))
            if is_scale and not 0.5 <= value <= 1.5:
                raise ValueError(f"{f.name}={value} outside 0.5..1.5: not the same airframe")
            if f.name.startswith("servo_") and not -0.5 <= value <= 0.5:
                raise ValueError(f"{f.name}={value} outside -0.5..0.5 of full tilt")
        if any(abs(c) > 0.2 for c in self.cg_offset_frd_m):
            raise ValueError(f"cg_offset_frd_m={self.cg_offset_frd_m} beyond 0.2 m")

    @classmethod
    def sample(cls, seed: int, spread: float = 0.03) -> AirframeVariation:
        """A seeded random airframe: scales 1 + N(0, spread), clipped at 3 sigma.

        spread: relative 1-sigma spread of the scales (0.03 = 3 %). Servo trim offsets get
        N(0, spread) of full tilt; the payload N(0, spread * 0.302 kg), i.e. 9 g 1-sigma at 3 %
        (the CoaX's mass), placed N(0, spread/3 m) per axis off the nominal CG (1 cm at 3 %).
        The same seed always gives the same airframe.
        """
        if not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if not math.isfinite(spread) or not 0.0 <= spread <= 0.1:
            raise ValueError(f"spread must be in 0..0.1, got {spread!r}")
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED_A1F]))

        def scale() -> float:
            return float(1.0 + spread * np.clip(rng.standard_normal(), -3.0, 3.0))

        def offset(sigma: float) -> float:
            return float(sigma * np.clip(rng.standard_normal(), -3.0, 3.0))

        return cls(
            motor_scale_upper=scale(),
            motor_scale_lower=scale(),
            thrust_scale_upper=scale(),
            thrust_scale_lower=scale(),
            torque_scale_upper=scale(),
            torque_scale_lower=scale(),
            servo_roll_offset=offset(spread),
            servo_pitch_offset=offset(spread),
            payload_kg=offset(spread * NOMINAL_PAYLOAD_REFERENCE_KG),
            cg_offset_frd_m=(offset(spread / 3.0), offset(spread / 3.0), offset(spread / 3.0)),
        )

    def is_nominal(self) -> bool:
        """True for the nominal airframe."""
        return self == AirframeVariation()


# The mass figure payload spreads are relative to: the CoaX's 0.302 kg.
NOMINAL_PAYLOAD_REFERENCE_KG = 0.302
