"""The status table: one row per vehicle, plain text, widths fitted to the content."""

from __future__ import annotations

import math
from collections.abc import Mapping

from gcs.vehicle_state import VehicleState

COLUMNS = (
    "id",
    "mode",
    "armed",
    "pos_ned_m",
    "vel_ned_mps",
    "batt",
    "est",
    "link",
    "hb_s",
    "landed",
    "last_statustext",
)


def _vec(v: tuple[float, ...] | None, fmt: str = "{:+.2f}") -> str:
    return "-" if v is None else " ".join(fmt.format(x) for x in v)


def row(state: VehicleState, now_s: float) -> list[str]:
    """Table cells for one vehicle. now_s: the same monotonic clock the state was stamped on."""
    if state.battery_v is None:
        batt = "-"
    else:
        pct = "" if state.battery_remaining_frac is None else f" {state.battery_remaining_frac:.0%}"
        batt = f"{state.battery_v:.2f}V{pct}"
    age = state.seconds_since_heartbeat(now_s)
    text = state.last_statustext
    return [
        str(state.sysid),
        state.mode_name,
        "ARMED" if state.armed else "disarmed",
        _vec(state.pos_ned_m),
        _vec(state.vel_ned_mps),
        batt,
        state.estimator_health,
        f"{state.link_quality_frac:.0%}",
        "-" if math.isinf(age) else f"{age:.1f}",
        state.landed_state,
        "-" if text is None else f"[{text.severity_name}] {text.text}"[:60],
    ]


def format_table(states: Mapping[int, VehicleState], now_s: float) -> str:
    """The whole table as text, vehicles by system id."""
    rows = [list(COLUMNS)] + [row(states[s], now_s) for s in sorted(states)]
    if len(rows) == 1:
        return "no vehicles heard"
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows
    )
