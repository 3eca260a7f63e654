"""The flight modes this vehicle flies: one entry per mode file under modes/.

Everything that lists modes or asks about one reads a registry: the commander (which modes may
be entered, and one instance of each to fly), the failsafes (a mode's flags) and telemetry's
AVAILABLE_MODES (autopilot/mavlink/mode_info.py). A mode identity (flightcore.modes) without an
entry is known on the wire but not available: FLOCK, until the flock issue adds modes/flock.py
and its line below. Adding a mode is its file and one entry in MODES.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from autopilot.commander.mode import Mode, ModeFlags
from autopilot.commander.modes.altctl import AltctlMode
from autopilot.commander.modes.hold import HoldMode
from autopilot.commander.modes.land import LandMode
from autopilot.commander.modes.manual import ManualMode
from autopilot.commander.modes.mission import MissionMode
from autopilot.commander.modes.offboard import OffboardMode
from autopilot.commander.modes.posctl import PosctlMode
from autopilot.commander.modes.rtl import ReturnMode
from autopilot.commander.modes.stabilized import StabilizedMode
from autopilot.commander.modes.takeoff import TakeoffMode
from flightcore.modes import FlightMode


class ModeRegistry:
    """Mode classes by identity, in the order given."""

    def __init__(self, modes: Iterable[type[Mode]]) -> None:
        self._classes: dict[FlightMode, type[Mode]] = {}
        for cls in modes:
            if cls.identity in self._classes:
                raise ValueError(f"{cls.identity.name} registered twice")
            self._classes[cls.identity] = cls

    def __contains__(self, mode: object) -> bool:
        return mode in self._classes

    def __iter__(self) -> Iterator[FlightMode]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    def flags(self, mode: FlightMode) -> ModeFlags:
        """What `mode` declares; KeyError for a mode without a file."""
        cls = self._classes.get(mode)
        if cls is None:
            raise KeyError(f"{mode.name} has no mode file")
        return cls.flags

    def instances(self) -> dict[FlightMode, Mode]:
        """One fresh instance of every mode: what one commander flies."""
        return {mode: cls() for mode, cls in self._classes.items()}

    def with_mode(self, cls: type[Mode]) -> ModeRegistry:
        """This registry and one more mode (e.g. a mode under test)."""
        return ModeRegistry((*self._classes.values(), cls))


MODES = ModeRegistry(
    (
        ManualMode,
        StabilizedMode,
        AltctlMode,
        PosctlMode,
        TakeoffMode,
        HoldMode,
        MissionMode,
        ReturnMode,
        LandMode,
        OffboardMode,
    )
)
