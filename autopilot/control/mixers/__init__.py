"""One mixer per airframe, and the parameter that says which one a vehicle flies.

CA_AIRFRAME (the name PX4 gives its mixer selection; the values are this project's) picks the
mixer from AIRFRAMES. Adding an airframe is one mixer module and one entry here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from autopilot.control.mixers.base import MixBatch, Mixer, MixerBase, MixerResult
from autopilot.control.mixers.coax import COAX_MIXER_PARAMS, CoaxMixer
from autopilot.control.mixers.xcell import XCELL_MIXER_PARAMS, XCellMixer
from autopilot.control.param_rows import Params
from autopilot.params import ParamGroup, ParamSpec


@dataclass(frozen=True, slots=True)
class AirframeMixer:
    """An airframe's mixer: its CA_AIRFRAME value, the name the SITL models use
    (sitl/aircraft/<name>), the mixer class and its parameters."""

    index: int
    name: str
    make: Callable[[Params, int], Mixer]
    params: ParamGroup


AIRFRAMES = (
    AirframeMixer(0, "coax", CoaxMixer, COAX_MIXER_PARAMS),
    AirframeMixer(1, "xcell", XCellMixer, XCELL_MIXER_PARAMS),
)

AIRFRAME_PARAMS = ParamGroup(
    ParamSpec(
        "CA_AIRFRAME",
        0,
        0,
        len(AIRFRAMES) - 1,
        "enum",
        "Mixer: " + ", ".join(f"{a.index} {a.name}" for a in AIRFRAMES) + " (at arming)",
    ),
)

# Every mixer's parameters and the selection: what a vehicle declares.
MIXER_PARAMS = (AIRFRAME_PARAMS, *(a.params for a in AIRFRAMES))


def airframe(key: int | float | str) -> AirframeMixer:
    """The airframe of a CA_AIRFRAME value or a model name; ValueError naming the known ones."""
    for a in AIRFRAMES:
        if key == a.name or (not isinstance(key, str) and key == a.index):
            return a
    known = ", ".join(f"{a.index} ({a.name})" for a in AIRFRAMES)
    raise ValueError(f"no mixer for airframe {key!r}; known: {known}")


def make_mixer(params: Mapping[str, float], n: int = 1) -> Mixer:
    """The mixer CA_AIRFRAME selects, for n rows sharing params."""
    if "CA_AIRFRAME" not in params:
        raise ValueError("make_mixer: parameter CA_AIRFRAME missing")
    return airframe(params["CA_AIRFRAME"]).make(params, n)


__all__ = [
    "AIRFRAMES",
    "AIRFRAME_PARAMS",
    "COAX_MIXER_PARAMS",
    "MIXER_PARAMS",
    "XCELL_MIXER_PARAMS",
    "AirframeMixer",
    "CoaxMixer",
    "MixBatch",
    "Mixer",
    "MixerBase",
    "MixerResult",
    "XCellMixer",
    "airframe",
    "make_mixer",
]
