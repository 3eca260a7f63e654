"""SensorConfig: every sensor's config in one dataclass, with presets."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from sitl.sensors.battery import BatteryConfig
from sitl.sensors.imu import ImuConfig
from sitl.sensors.magnetometer import MagConfig
from sitl.sensors.overrides import apply_overrides
from sitl.sensors.rotor_encoder import RotorEncoderConfig
from sitl.sensors.sonar import SonarConfig

PRESETS = ("mpu6000", "memsense")


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """One helicopter's sensors. Change one part with dataclasses.replace, e.g.
    replace(cfg, sonar=replace(cfg.sonar, dropout_prob=0.1))."""

    imu: ImuConfig = field(default_factory=ImuConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    sonar: SonarConfig = field(default_factory=SonarConfig)
    rotor_encoder: RotorEncoderConfig = field(default_factory=RotorEncoderConfig)
    battery: BatteryConfig = field(default_factory=BatteryConfig)

    def __post_init__(self) -> None:
        expected = {
            "imu": ImuConfig,
            "mag": MagConfig,
            "sonar": SonarConfig,
            "rotor_encoder": RotorEncoderConfig,
            "battery": BatteryConfig,
        }
        for name, kind in expected.items():
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"SensorConfig.{name} must be a {kind.__name__}")

    @staticmethod
    def preset(name: str) -> SensorConfig:
        """ "mpu6000": the MPU-6000 class IMU of a modern toy autopilot board; "memsense": the
        paper's Memsense nIMU, far noisier. The other sensors are the same in both."""
        if name not in PRESETS:
            raise ValueError(f"unknown sensor preset {name!r}: use one of {PRESETS}")
        return SensorConfig(imu=ImuConfig.preset(name))

    @staticmethod
    def from_mapping(table: Mapping[str, Any]) -> SensorConfig:
        """A config from a scenario file's [sensors] table: an optional "preset" (default
        "mpu6000") and nested overrides, e.g. {"preset": "memsense", "sonar": {"dropout_prob":
        0.1}, "mag": {"earth": {"declination_deg": 2.5}}}. Errors name the dotted field."""
        rest = dict(table)
        preset = rest.pop("preset", "mpu6000")
        return apply_overrides(SensorConfig.preset(str(preset)), rest)
