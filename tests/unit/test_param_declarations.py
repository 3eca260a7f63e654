"""One declaration per parameter: a default is written in its ParamSpec and nowhere else, every
spec names its unit, and the angles a person sets are in degrees (as PX4's are)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import pkgutil
from pathlib import Path

import pytest

import autopilot
from autopilot.control.cascaded_pid import CONTROL_PARAMS, CascadedPid
from autopilot.failsafe import FAILSAFE_PARAMS, FailsafeConfig
from autopilot.guidance.params import GUIDANCE_PARAMS, GuidanceConfig
from autopilot.mavlink.telemetry import TELEMETRY_PARAMS
from autopilot.params import ParamRegistry, ParamSpec
from autopilot.vehicle import default_core

pytestmark = pytest.mark.unit

# The units a spec may name. Dimensionless ones are spelled out: "1" a ratio or gain, "norm" a
# normalised command, stick or integrator bound, "enum" a choice listed in the description,
# "count" a whole number; "SD" standard deviations (an innovation gate, as PX4's EKF2 gates).
UNITS = {
    *("s", "m", "m/s", "m/s2", "1/s", "1/s2", "Hz", "V", "gauss", "m/m"),
    *("deg", "deg/s", "s/rad", "1/rad", "s2/rad"),
    *("rad", "rad/s", "rad/s/rtHz", "rad/s2/rtHz", "m/s2/rtHz", "m/s3/rtHz"),
    *("1", "norm", "enum", "count", "SD"),
}
# The estimator's tuning stays in SI radians, as PX4's EKF2_* noise and gate parameters do; a
# rate *gain* is per radian whatever unit its loop's limits are set in.
RADIAN_PREFIXES = ("EKF_",)
PER_RADIAN_UNITS = {"s/rad", "1/rad", "s2/rad"}


def _vehicle_specs() -> list[ParamSpec]:
    return [s for g in (*default_core().param_groups, TELEMETRY_PARAMS) for s in g]


def test_every_spec_names_its_unit() -> None:
    bad = [f"{s.name}: {s.units!r}" for s in _vehicle_specs() if s.units not in UNITS]
    assert not bad, f"units outside the vocabulary of this test: {bad}"


def test_angles_a_person_sets_are_in_degrees() -> None:
    in_radians = [
        s.name
        for s in _vehicle_specs()
        if "rad" in s.units
        and s.units not in PER_RADIAN_UNITS
        and not s.name.startswith(RADIAN_PREFIXES)
    ]
    assert not in_radians, f"angle parameters declared in radians: {in_radians}"


def _config_classes() -> list[type]:
    """Every dataclass in autopilot/ built from parameters (it has a from_params classmethod)."""
    found = []
    root = Path(autopilot.__file__).parent
    for info in pkgutil.walk_packages([str(root)], prefix="autopilot."):
        module = importlib.import_module(info.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if (
                cls.__module__ == module.__name__
                and dataclasses.is_dataclass(cls)
                and hasattr(cls, "from_params")
            ):
                found.append(cls)
    return found


def test_configs_have_no_defaults_of_their_own() -> None:
    classes = _config_classes()
    assert {FailsafeConfig, GuidanceConfig} <= set(classes)
    own = [
        f"{cls.__name__}.{f.name}"
        for cls in classes
        for f in dataclasses.fields(cls)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    ]
    assert not own, f"config fields with a default beside their ParamSpec: {own}"


def test_configs_from_the_declared_defaults_are_the_registry_defaults() -> None:
    failsafe = FailsafeConfig.from_params(FAILSAFE_PARAMS.defaults())
    registry = ParamRegistry(default_core().param_groups)
    assert failsafe == FailsafeConfig.from_params(registry)
    assert failsafe.n_cells == 2 == registry["BAT_N_CELLS"]
    assert failsafe.tilt_max_rad == math.radians(registry["COM_TILT_MAX"])
    guidance = GuidanceConfig.from_params(GUIDANCE_PARAMS.defaults())
    assert guidance.manual_tilt_rad == math.radians(registry["MPC_MAN_TILT_MAX"])
    # Without the controller's speed limit guidance has none of its own.
    assert guidance.speed_max_mps == math.inf
    assert GuidanceConfig.from_params(registry).speed_max_mps == registry["MPC_XY_VEL_MAX"]


def test_the_controller_flies_the_same_radians() -> None:
    # The angle limits moved from radians to degrees; the loops must see the values they were
    # tuned with, exactly: 25 deg tilt, 3 and 2 rad/s rate limits.
    controller = CascadedPid(ParamRegistry(CONTROL_PARAMS))
    inside = controller._g  # the SI values its loops read
    assert inside["MPC_TILTMAX"] == math.radians(25.0)
    assert inside["MC_RP_RATE_MAX"] == 3.0
    assert inside["MC_YAWRATE_MAX"] == 2.0


def test_a_saved_default_reads_back_exactly(tmp_path: Path) -> None:
    registry = ParamRegistry(CONTROL_PARAMS)
    registry.set("MPC_XY_P", 0.1)  # a REAL32-style value keeps its short form
    registry.save(tmp_path / "p.params")
    text = (tmp_path / "p.params").read_text()
    assert "MPC_XY_P         0.1\n" in text
    back = ParamRegistry(CONTROL_PARAMS)
    back.load(tmp_path / "p.params")
    assert dict(back) == dict(registry)
