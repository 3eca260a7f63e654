"""Parameter files in the two formats people have.

MAVProxy (`param save`):   NAME value            one per line, '#' comments, any whitespace
QGroundControl:            sysid\tcompid\tNAME\tvalue\ttype   with '#' header comments

Values are REAL32 on our vehicles (docs/mavlink_contract.md), held here as Python floats.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from gcs.files.errors import FileFormatError, read_text

_NAME_RE = re.compile(r"^[A-Za-z0-9_]{1,16}$")
REAL32_TYPE = 9  # MAV_PARAM_TYPE_REAL32


@dataclass
class ParamFile:
    """values: name -> value, in file order. fmt: 'mavproxy' or 'qgc'. sysid/compid: from a QGC
    file (the vehicle it was saved from), None for MAVProxy files."""

    values: dict[str, float] = field(default_factory=dict)
    fmt: str = "mavproxy"
    sysid: int | None = None
    compid: int | None = None


def _check_name(name: str, path: str, where: str) -> None:
    if not _NAME_RE.match(name):
        raise FileFormatError(path, where, f"bad parameter name {name!r} (1-16 of A-Z a-z 0-9 _)")


def _value(text: str, path: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError as exc:
        raise FileFormatError(path, where, f"value {text!r} is not a number") from exc
    if not math.isfinite(v):
        raise FileFormatError(path, where, f"value {text!r} is not finite")
    return v


def parse_params(text: str, path: str = "<params>") -> ParamFile:
    """Either format, told apart by the first data line (5 tab-separated fields: QGC)."""
    out = ParamFile()
    decided = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        where = f"line {lineno}"
        tab_fields = [f.strip() for f in line.split("\t")]
        if not decided:
            out.fmt = "qgc" if len(tab_fields) == 5 else "mavproxy"
            decided = True
        if out.fmt == "qgc":
            if len(tab_fields) != 5:
                raise FileFormatError(
                    path, where, f"expected 5 tab-separated fields, got {len(tab_fields)}"
                )
            sys_text, comp_text, name, value_text, type_text = tab_fields
            if not (sys_text.isdigit() and comp_text.isdigit() and type_text.isdigit()):
                raise FileFormatError(path, where, "sysid, compid and type must be integers")
            sysid, compid = int(sys_text), int(comp_text)
            if out.sysid is None:
                out.sysid, out.compid = sysid, compid
            elif (sysid, compid) != (out.sysid, out.compid):
                raise FileFormatError(
                    path, where, f"component {sysid}/{compid} differs from {out.sysid}/{out.compid}"
                )
            if not 1 <= int(type_text) <= 10:
                raise FileFormatError(path, where, f"unknown MAV_PARAM_TYPE {type_text}")
        else:
            parts = line.split()
            if len(parts) != 2:
                raise FileFormatError(path, where, f"expected 'NAME value', got {line!r}")
            name, value_text = parts
        _check_name(name, path, where)
        if name in out.values:
            raise FileFormatError(path, where, f"parameter {name} given twice")
        out.values[name] = _value(value_text, path, where)
    return out


def load_params(path: str | Path) -> ParamFile:
    p = Path(path)
    return parse_params(read_text(p), str(p))


def _fmt_value(v: float) -> str:
    # repr of the float32-rounded value reads back to the same float32.
    return repr(float(v)) if not float(v).is_integer() else str(int(v))


def format_params(pf: ParamFile) -> str:
    if pf.fmt == "qgc":
        sysid = pf.sysid if pf.sysid is not None else 1
        compid = pf.compid if pf.compid is not None else 1
        lines = [
            f"# Onboard parameters for Vehicle {sysid}",
            "#",
            "# Stack: UltraSwarm",
            "# Vehicle: Coaxial helicopter",
            "#",
            "# Vehicle-Id Component-Id Name Value Type",
        ]
        lines += [
            f"{sysid}\t{compid}\t{name}\t{_fmt_value(v)}\t{REAL32_TYPE}"
            for name, v in pf.values.items()
        ]
    elif pf.fmt == "mavproxy":
        lines = [f"{name:<16} {_fmt_value(v)}" for name, v in pf.values.items()]
    else:
        raise ValueError(f"unknown parameter file format {pf.fmt!r}")
    return "\n".join(lines) + "\n"


def save_params(pf: ParamFile, path: str | Path) -> None:
    Path(path).write_text(format_params(pf), encoding="utf-8")


def diff_params(
    reference: dict[str, float], actual: dict[str, float], rel_tol: float = 1e-6
) -> list[tuple[str, float | None, float | None]]:
    """(name, reference value, actual value) for every name that differs or is missing from
    either side, sorted by name. Values equal within rel_tol (float32 rounding) are the same."""
    out = []
    for name in sorted(set(reference) | set(actual)):
        a, b = reference.get(name), actual.get(name)
        if a is None or b is None or not math.isclose(a, b, rel_tol=rel_tol, abs_tol=1e-9):
            out.append((name, a, b))
    return out
