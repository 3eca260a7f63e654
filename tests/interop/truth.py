"""What really flew: one vehicle's track from the SITL truth log, in SI units on sim time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Track:
    """t_s: (T,) sim time in s; pos_ned_m, v_ned_mps: (T, 3) arena NED; armed, on_ground: (T,)."""

    t_s: np.ndarray
    pos_ned_m: np.ndarray
    v_ned_mps: np.ndarray
    armed: np.ndarray
    on_ground: np.ndarray


def track_of(runs: dict[int, dict[str, np.ndarray]], sysid: int) -> Track:
    """The track of `sysid` from `read_truth_log(...)[1]`."""
    if sysid not in runs:
        raise AssertionError(f"truth log has no vehicle {sysid} (has {sorted(runs)})")
    r = runs[sysid]
    return Track(
        t_s=r["t_us"] / 1e6,
        pos_ned_m=np.column_stack([r["n"], r["e"], r["d"]]),
        v_ned_mps=np.column_stack([r["vn"], r["ve"], r["vd"]]),
        armed=r["armed"] > 0.5,
        on_ground=r["on_ground"] > 0.5,
    )


def visited_within(pos_ned_m: np.ndarray, target_ned_m: np.ndarray) -> float:
    """Closest 3-D approach (m) of a track (T, 3) to a point (3,)."""
    if len(pos_ned_m) == 0:
        return float("inf")
    return float(np.min(np.linalg.norm(pos_ned_m - target_ned_m, axis=1)))
