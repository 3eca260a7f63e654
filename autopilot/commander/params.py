"""The commander's parameters: every group it reads (guidance, land detector, offboard,
failsafes, prearm and its own) and the view through which the commander and its modes read
them."""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from autopilot.failsafe import FAILSAFE_PARAMS
from autopilot.guidance.land_detector import LAND_DETECTOR_PARAMS
from autopilot.guidance.offboard import OFFBOARD_PARAMS
from autopilot.guidance.params import GUIDANCE_PARAMS
from autopilot.params import ParamGroup, ParamSpec
from autopilot.prearm import PREARM_PARAMS

COMMANDER_OWN_PARAMS = ParamGroup(
    ParamSpec("COM_DISARM_LAND", 2.0, 0.0, 20.0, "s", "Disarm this long after touchdown"),
    ParamSpec("COM_DISARM_PRFLT", 10.0, 0.0, 60.0, "s", "Disarm if no takeoff this long (0 off)"),
)

COMMANDER_PARAMS: tuple[ParamGroup, ...] = (
    GUIDANCE_PARAMS,
    LAND_DETECTOR_PARAMS,
    OFFBOARD_PARAMS,
    FAILSAFE_PARAMS,
    PREARM_PARAMS,
    COMMANDER_OWN_PARAMS,
)


class CommanderParams(Mapping[str, float]):
    """The commander's view of the parameters: values from the given mapping (live, so a
    ParamRegistry change takes effect on the next step), declared defaults for names it lacks."""

    def __init__(self, source: Mapping[str, float]) -> None:
        self._source = source
        self._specs = {spec.name: spec for group in COMMANDER_PARAMS for spec in group}
        for name, spec in self._specs.items():
            if name in source:
                spec.check(source[name])  # raises ParamError: refuse a bad value at once

    def __getitem__(self, name: str) -> float:
        if name in self._source:
            return float(self._source[name])
        return self._specs[name].default

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    @property
    def revision(self) -> int | None:
        rev = getattr(self._source, "revision", None)
        return rev if isinstance(rev, int) else None
