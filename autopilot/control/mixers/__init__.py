"""One mixer per airframe, and the parameter that says which one a vehicle flies.

CA_AIRFRAME (the name PX4 gives its mixer selection; the values are this project's) picks the
mixer from AIRFRAMES. Each airframe also carries the baseline controller's gain set for it and
whatever else differs (`airframe_defaults`): the parameters' defaults are the coax's, and another
airframe flies with its own values of the ones it changes. Adding an airframe is one mixer
module and one entry here.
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
    defaults: tuple[tuple[str, float], ...] = ()  # its values where not the parameter defaults


# The XCell-60 (sitl/aircraft/xcell/README.md) against the coax the defaults were tuned on: no
# flybar, so its hover is unstable and the rate loop alone stabilises it; a stiff rotor head
# (54 N m/rad + thrust x hub height, ~10 N m per unit cyclic: ~57 / 30 rad/s^2 on roll / pitch)
# whose flapping lag (0.05 s) damps the rates by itself (~20 / 11 1/s). Rate P about twice the
# flapping's own damping on each axis (roll 0.3, pitch 0.3 on half the roll authority; roll at
# 0.15 left a growing 2.5 s lateral oscillation after a 3.6 m step, measured in-process), no D
# (the flapping damps; the coax's D is there for its bar mode), I for the cyclic trim (the
# translating tendency's 4.9 deg of roll).
# Yaw: the tail gives ~160 rad/s^2 per unit yaw demand, close to the coax's per unit
# differential, so its gains stay. A 60-size machine flies faster: the paper's 3.05 m/s. The
# paper's XCell burnt glow fuel: no flight battery to monitor (BAT_N_CELLS 0).
XCELL_DEFAULTS = (
    ("MC_ROLLRATE_P", 0.3),
    ("MC_ROLLRATE_I", 0.6),
    ("MC_ROLLRATE_D", 0.0),
    ("MC_PITCHRATE_P", 0.3),
    ("MC_PITCHRATE_I", 0.6),
    ("MC_PITCHRATE_D", 0.0),
    ("MPC_XY_VEL_MAX", 3.5),
    ("MPC_XY_CRUISE", 3.0),
    ("MPC_Z_VEL_MAX_UP", 2.0),
    ("MPC_Z_VEL_MAX_DN", 1.5),
    ("BAT_N_CELLS", 0.0),
)

AIRFRAMES = (
    AirframeMixer(0, "coax", CoaxMixer, COAX_MIXER_PARAMS),
    AirframeMixer(1, "xcell", XCellMixer, XCELL_MIXER_PARAMS, XCELL_DEFAULTS),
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


def airframe_defaults(key: int | float | str) -> tuple[tuple[str, float], ...]:
    """The parameters that make a vehicle fly an airframe: CA_AIRFRAME and the baseline's gain
    set for it (ValueError for an unknown airframe)."""
    a = airframe(key)
    return (("CA_AIRFRAME", float(a.index)), *a.defaults)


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
    "airframe_defaults",
    "make_mixer",
]
