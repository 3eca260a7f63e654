"""Files people already have: QGroundControl .plan and QGC WPL 110 .waypoints missions,
MAVProxy and QGC parameter files. Every reader either returns the whole file's content or raises
`FileFormatError` naming the line or field; it never returns half a file.
"""

from gcs.files.errors import FileFormatError
from gcs.files.mission_file import load_mission, save_mission
from gcs.files.mission_item import Mission, MissionItem, mission_from_items
from gcs.files.params_file import ParamFile, load_params, save_params

__all__ = [
    "FileFormatError",
    "Mission",
    "MissionItem",
    "ParamFile",
    "load_mission",
    "load_params",
    "mission_from_items",
    "save_mission",
    "save_params",
]
