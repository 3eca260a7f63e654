"""Mission files by format: a .plan (QGroundControl JSON) or a QGC WPL 110 .waypoints file,
read and written through the format's own module (gcs/files/plan.py, gcs/files/waypoints.py)."""

from __future__ import annotations

from pathlib import Path

from gcs.files import plan, waypoints
from gcs.files.errors import FileFormatError, read_text
from gcs.files.mission_item import Mission


def load_mission(path: str | Path) -> Mission:
    """Read a .plan (JSON) or .waypoints / .txt (QGC WPL 110) file."""
    p = Path(path)
    text = read_text(p)
    if p.suffix.lower() == ".plan":
        return plan.parse_plan(text, str(p))
    if text.lstrip().startswith("QGC WPL"):
        return waypoints.parse_waypoints(text, str(p))
    raise FileFormatError(str(p), "line 1", "neither a .plan file nor a 'QGC WPL 110' file")


def save_mission(mission: Mission, path: str | Path) -> None:
    """Write by extension: .plan as QGroundControl JSON, anything else as QGC WPL 110."""
    p = Path(path)
    text = (
        plan.format_plan(mission)
        if p.suffix.lower() == ".plan"
        else waypoints.format_waypoints(mission)
    )
    p.write_text(text, encoding="utf-8")
