"""QGroundControl .plan files (JSON, "fileType": "Plan", mission version 2).

Only SimpleItem entries map one-to-one onto mission items; a ComplexItem (survey, corridor scan,
structure scan) is QGC's own generator and is refused with a message saying so, rather than
flown wrongly.
"""

from __future__ import annotations

import json
import math
from typing import Any

from gcs.files.errors import FileFormatError
from gcs.files.mission_item import Mission, MissionItem


def _number(value: Any, path: str, where: str, allow_null: bool = True) -> float:
    if value is None and allow_null:
        return math.nan  # QGC writes NaN params as null
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FileFormatError(path, where, f"expected a number, got {value!r}")
    return float(value)


def _int(value: Any, path: str, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FileFormatError(path, where, f"expected an integer, got {value!r}")
    return value


def parse_plan(text: str, path: str = "<plan>") -> Mission:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(path, f"line {exc.lineno} column {exc.colno}", exc.msg) from exc
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise FileFormatError(path, "fileType", 'not a QGroundControl plan (fileType != "Plan")')
    mission_doc = doc.get("mission")
    if not isinstance(mission_doc, dict):
        raise FileFormatError(path, "mission", "missing or not an object")
    version = mission_doc.get("version")
    if version != 2:
        raise FileFormatError(path, "mission.version", f"version {version!r}; only 2 is read")
    items_doc = mission_doc.get("items")
    if not isinstance(items_doc, list):
        raise FileFormatError(path, "mission.items", "missing or not a list")
    items = []
    for i, entry in enumerate(items_doc):
        where = f"mission.items[{i}]"
        if not isinstance(entry, dict):
            raise FileFormatError(path, where, "not an object")
        kind = entry.get("type")
        if kind == "ComplexItem":
            raise FileFormatError(
                path,
                where,
                f"ComplexItem {entry.get('complexItemType', '?')!r} is not supported; "
                "convert it to waypoints in QGroundControl first",
            )
        if kind != "SimpleItem":
            raise FileFormatError(path, f"{where}.type", f"unknown item type {kind!r}")
        command = _int(entry.get("command"), path, f"{where}.command")
        frame = _int(entry.get("frame"), path, f"{where}.frame")
        params_doc = entry.get("params")
        if not isinstance(params_doc, list) or len(params_doc) != 7:
            raise FileFormatError(path, f"{where}.params", "expected a list of 7 numbers or nulls")
        params = tuple(_number(v, path, f"{where}.params[{j}]") for j, v in enumerate(params_doc))
        autocontinue = entry.get("autoContinue", True)
        if not isinstance(autocontinue, bool):
            raise FileFormatError(path, f"{where}.autoContinue", "expected true or false")
        try:
            items.append(MissionItem(command, frame, params, autocontinue))  # type: ignore[arg-type]
        except ValueError as exc:
            raise FileFormatError(path, where, str(exc)) from exc
    home = None
    home_doc = mission_doc.get("plannedHomePosition")
    if home_doc is not None:
        if not isinstance(home_doc, list) or len(home_doc) != 3:
            raise FileFormatError(path, "mission.plannedHomePosition", "expected [lat, lon, alt]")
        home = tuple(
            _number(v, path, f"mission.plannedHomePosition[{j}]", allow_null=False)
            for j, v in enumerate(home_doc)
        )
    cruise = mission_doc.get("cruiseSpeed")
    hover = mission_doc.get("hoverSpeed")
    return Mission(
        items=items,
        home=home,  # type: ignore[arg-type]
        home_in_items=False,
        cruise_speed_mps=None if cruise is None else _number(cruise, path, "mission.cruiseSpeed"),
        hover_speed_mps=None if hover is None else _number(hover, path, "mission.hoverSpeed"),
    )


def _json_number(v: float) -> float | int | None:
    if math.isnan(v):
        return None
    return int(v) if float(v).is_integer() and abs(v) < 2**31 else v


def format_plan(mission: Mission) -> str:
    """The mission as a QGC plan; a home item at seq 0 goes to plannedHomePosition instead."""
    items = mission.items
    home = mission.home
    if mission.home_in_items and items:
        h = items[0]
        home = (h.params[4], h.params[5], h.params[6])
        items = items[1:]
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "UltraSwarm",
        "mission": {
            "cruiseSpeed": mission.cruise_speed_mps
            if mission.cruise_speed_mps is not None
            else 1.0,
            "firmwareType": 0,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": mission.hover_speed_mps if mission.hover_speed_mps is not None else 1.0,
            "items": [
                {
                    "autoContinue": it.autocontinue,
                    "command": it.command,
                    "doJumpId": seq + 1,
                    "frame": it.frame,
                    "params": [_json_number(v) for v in it.params],
                    "type": "SimpleItem",
                }
                for seq, it in enumerate(items)
            ],
            "plannedHomePosition": list(home) if home is not None else [0, 0, 0],
            "vehicleType": 4,  # MAV_TYPE_HELICOPTER: what QGC knows of a coaxial
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4) + "\n"
