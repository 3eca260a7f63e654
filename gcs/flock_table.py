"""The live flock table: one row per vehicle from its US_FLOCK_STATUS, and a line of flock
measures (gcs/flock_metrics.py) from every vehicle's LOCAL_POSITION_NED."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from gcs import flock_metrics as fm
from gcs.flock_protocol import STATE_NAMES
from gcs.vehicle_state import VehicleState

COLUMNS = (
    "id",
    "mode",
    "flock",
    "heard",
    "stale",
    "lost",
    "nearest_m",
    "age_s",
    "reference",
    "offset_ned_m",
    "err_m",
    "v_cmd_mps",
)
CONNECTED_RADIUS_M = 3.0  # FLK_NB_RAD's default
STATUS_FRESH_S = 2.0  # an older US_FLOCK_STATUS is not shown (the vehicle left FLOCK)


def _num(x: float, fmt: str = "{:.2f}") -> str:
    return "-" if not math.isfinite(x) else fmt.format(x)


def _vec(values: tuple[float, ...]) -> str:
    return " ".join(f"{v:+.2f}" for v in values)


def row(state: VehicleState, now_s: float) -> list[str]:
    """Cells for one vehicle (now_s: the clock the state was stamped on)."""
    msg: Any = state.last_messages.get("US_FLOCK_STATUS")
    rx = state.flock_status_s
    stale = msg is None or rx is None or now_s - rx > STATUS_FRESH_S
    head = [str(state.sysid), state.mode_name]
    if stale:
        return head + ["-"] * (len(COLUMNS) - 2)
    reference = "centroid" if msg.reference == 0 else f"leader {msg.leader_sysid}"
    state_value = getattr(msg, "state", 0)
    return [
        *head,
        STATE_NAMES.get(state_value, str(state_value)),
        str(msg.neighbors_seen),
        str(msg.neighbors_stale),
        str(msg.lost_frames),
        _num(msg.nearest_distance),
        _num(getattr(msg, "data_age", math.nan), "{:.3f}"),
        reference,
        _vec((msg.offset_x, msg.offset_y, msg.offset_z)),
        _num(getattr(msg, "offset_error", math.nan)),
        _vec((msg.vx_cmd, msg.vy_cmd, msg.vz_cmd)),
    ]


def flock_line(states: Mapping[int, VehicleState]) -> str:
    """The flock's measures now, from the vehicles' own position and velocity estimates."""
    known = [s for s in states.values() if s.pos_ned_m is not None and s.vel_ned_mps is not None]
    if len(known) < 2:
        return f"flock: {len(known)} vehicle(s) with a position"
    pos = np.array([s.pos_ned_m for s in known], dtype=float)
    vel = np.array([s.vel_ned_mps for s in known], dtype=float)
    d = fm.pairwise_distances(pos)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    pol = float(fm.polarisation(vel, 0.15))
    nearest = float(fm.nearest_neighbor_distances(pos).mean())
    return (
        f"flock: {len(known)} vehicles, closest {known[i].sysid}-{known[j].sysid} "
        f"{float(d[i, j]):.2f} m, mean nearest {nearest:.2f} m, "
        f"polarisation {_num(pol)}, components {fm.connected_components(pos, CONNECTED_RADIUS_M)} "
        f"({CONNECTED_RADIUS_M:g} m)"
    )


def format_flock_table(states: Mapping[int, VehicleState], now_s: float) -> str:
    """The table and the flock line, vehicles by system id."""
    rows = [list(COLUMNS)] + [row(states[s], now_s) for s in sorted(states)]
    if len(rows) == 1:
        return "no vehicles heard"
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join([*lines, flock_line(states)])
