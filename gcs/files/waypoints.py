"""QGC WPL 110 waypoint files (MAVProxy, Mission Planner, QGC export).

    QGC WPL 110
    <seq>\t<current>\t<frame>\t<command>\t<p1>\t<p2>\t<p3>\t<p4>\t<x/lat>\t<y/lon>\t<z/alt>\t<autocontinue>

Line 2 (seq 0) is the home position, by convention of the tools that write the format.
"""

from __future__ import annotations

import math

from gcs.files.errors import FileFormatError
from gcs.files.mission_item import Mission, MissionItem

HEADER = "QGC WPL 110"
_FIELDS = 12


def parse_waypoints(text: str, path: str = "<waypoints>") -> Mission:
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise FileFormatError(path, "line 1", f"expected header {HEADER!r}")
    items: list[MissionItem] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line:
            continue
        # The format says tabs; hand-edited files often have spaces, which carry no ambiguity.
        fields = line.split("\t") if "\t" in line else line.split()
        fields = [f.strip() for f in fields]
        where = f"line {lineno}"
        if len(fields) != _FIELDS:
            raise FileFormatError(path, where, f"expected {_FIELDS} fields, got {len(fields)}")
        try:
            seq, current, frame, command = (int(f) for f in fields[:4])
        except ValueError as exc:
            raise FileFormatError(path, where, f"seq/current/frame/command: {exc}") from exc
        if seq != len(items):
            raise FileFormatError(path, where, f"seq {seq} out of order (expected {len(items)})")
        try:
            params = tuple(float(f) for f in fields[4:11])
        except ValueError as exc:
            raise FileFormatError(path, where, f"parameter: {exc}") from exc
        if fields[11] not in ("0", "1"):
            raise FileFormatError(path, where, f"autocontinue {fields[11]!r} is not 0 or 1")
        try:
            item = MissionItem(command, frame, params, fields[11] == "1", current == 1)  # type: ignore[arg-type]
        except ValueError as exc:
            raise FileFormatError(path, where, str(exc)) from exc
        items.append(item)
    if not items:
        raise FileFormatError(path, "line 2", "no home line")
    home = items[0].params
    return Mission(items=items, home=(home[4], home[5], home[6]), home_in_items=True)


def _fmt(v: float) -> str:
    if math.isnan(v):
        return "nan"
    return f"{v:.8f}" if not float(v).is_integer() else f"{v:.6f}"


def format_waypoints(mission: Mission) -> str:
    """The mission in QGC WPL 110; without a home item, one is made from mission.home."""
    items = list(mission.items)
    if not mission.home_in_items:
        lat, lon, alt = mission.home if mission.home is not None else (0.0, 0.0, 0.0)
        items.insert(0, MissionItem(16, 0, (0, 0, 0, 0, lat, lon, alt), True, True))
    out = [HEADER]
    for seq, it in enumerate(items):
        cols = [str(seq), "1" if it.current else "0", str(it.frame), str(it.command)]
        cols += [_fmt(v) for v in it.params]
        cols.append("1" if it.autocontinue else "0")
        out.append("\t".join(cols))
    return "\n".join(out) + "\n"
