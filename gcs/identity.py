"""Who the GCS is on the wire.

System 246 / component 191: not 255/190 (QGC's identity, which MAVSDK ignores) and not MAVSDK's
245/190 or MAVProxy's 255/230, so all of them can share a vehicle with us.
"""

from __future__ import annotations

GCS_SYSTEM_ID = 246
GCS_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER: any GCS-like id other than 190
AUTOPILOT_COMPONENT_ID = 1
