"""The parameter registry: one home for every tunable number of the autopilot.

Each module declares its parameters beside the code that uses them:

    PARAMS = ParamGroup(
        ParamSpec("MPC_XY_P", 1.0, 0.0, 10.0, "1/s", "Horizontal position gain"),
    )

and the runtime builds one `ParamRegistry` from all groups. Values are floats (MAVLink REAL32 only:
see docs/mavlink_contract.md); names are at most 16 characters, as PARAM_VALUE allows.

A default is written once, in its ParamSpec: the typed config objects the pure code takes
(FailsafeConfig, GuidanceConfig) have no defaults of their own and are built with `from_params`
(from the registry, or from `GROUP.defaults()`). Every spec names its unit; angles a person sets
are in degrees (deg, deg/s), as PX4's are, and become radians where the config is built.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

PARAM_NAME_MAX = 16


class ParamError(ValueError):
    """A parameter name, value or file that was refused; nothing was changed."""


class UnknownParamError(ParamError, KeyError):
    """No parameter of that name (a KeyError too, so Mapping.get and `in` work)."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True, slots=True)
class ParamSpec:
    name: str
    default: float
    min: float
    max: float
    units: str
    description: str

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= PARAM_NAME_MAX or not self.name.isascii():
            raise ParamError(
                f"parameter name {self.name!r} must be 1..{PARAM_NAME_MAX} ASCII chars"
            )
        if not self.min <= self.default <= self.max:
            raise ParamError(
                f"{self.name}: default {self.default} outside [{self.min}, {self.max}]"
            )

    def check(self, value: float) -> float:
        value = float(value)
        if math.isnan(value) or not self.min <= value <= self.max:
            raise ParamError(
                f"{self.name}={value:g} refused: allowed {self.min:g}..{self.max:g} {self.units}"
            )
        return value


class ParamGroup(tuple[ParamSpec, ...]):
    """The parameters one module declares."""

    def __new__(cls, *specs: ParamSpec) -> ParamGroup:
        return super().__new__(cls, specs)

    def defaults(self) -> dict[str, float]:
        """name -> declared default: what a config's from_params reads when nothing was set
        (the one place a default is written is its ParamSpec)."""
        return {spec.name: spec.default for spec in self}


def _exact_text(value: float) -> str:
    """%.9g (all a REAL32 set over MAVLink needs), or repr where that would not read back as
    exactly value (a default such as MC_RP_RATE_MAX, 3 rad/s declared in deg/s)."""
    short = f"{value:.9g}"
    return short if float(short) == value else repr(value)


class ParamRegistry(Mapping[str, float]):
    """Current values of all declared parameters, in a stable order (for PARAM_VALUE indices).
    A read-only Mapping of name -> value; change values with set / update / load."""

    def __init__(self, groups: Iterable[Iterable[ParamSpec]]) -> None:
        self._specs: dict[str, ParamSpec] = {}
        for group in groups:
            for spec in group:
                if spec.name in self._specs and self._specs[spec.name] != spec:
                    raise ParamError(f"parameter {spec.name} declared twice, differently")
                self._specs[spec.name] = spec
        self._names = sorted(self._specs)
        self._values = {name: self._specs[name].default for name in self._names}
        self.revision = 0  # +1 on every change, so users can cache derived values

    def __len__(self) -> int:
        return len(self._names)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __getitem__(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise UnknownParamError(f"no parameter {name!r}") from None

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise UnknownParamError(f"no parameter {name!r}") from None

    def index(self, name: str) -> int:
        self.spec(name)
        return self._names.index(name)

    def name_at(self, index: int) -> str:
        if not 0 <= index < len(self._names):
            raise ParamError(f"no parameter at index {index}")
        return self._names[index]

    def set(self, name: str, value: float) -> float:
        """Set one value; raises ParamError (and changes nothing) when out of range or unknown."""
        checked = self.spec(name).check(value)
        if self._values[name] != checked:
            self._values[name] = checked
            self.revision += 1
        return checked

    def update(self, values: dict[str, float]) -> None:
        """Set several values at once: all or none."""
        checked = {name: self.spec(name).check(v) for name, v in values.items()}
        for name, v in checked.items():
            self._values[name] = v
        self.revision += 1

    def save(self, path: Path) -> None:
        """Write `NAME value` lines (MAVProxy's parameter file format), atomically."""
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text("".join(f"{n:<16} {_exact_text(self._values[n])}\n" for n in self._names))
        tmp.replace(path)

    def load(self, path: Path) -> None:
        """Read a file written by `save` (or MAVProxy); unknown names or bad values refuse the whole
        file with the line number."""
        values: dict[str, float] = {}
        for lineno, raw in enumerate(path.read_text().splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 2:
                raise ParamError(f"{path}:{lineno}: expected 'NAME value', got {raw!r}")
            try:
                values[parts[0]] = self.spec(parts[0]).check(float(parts[1]))
            except (ParamError, ValueError) as exc:
                raise ParamError(f"{path}:{lineno}: {exc}") from None
        self.update(values)
