"""Where several vehicles are sent: patterns that spread a group about a point, and the check
that refuses points closer together than the keep-out distance (issue 16: the GCS warns first).

Patterns (offsets from the centre, arena NED, metres, their mean zero so that a formation about
the flock's centroid is consistent):

    circle   evenly on a circle whose chord between neighbours is `spacing_m`
    line     along east, `spacing_m` apart
    grid     a square grid, rows north to south, `spacing_m` apart

The same offsets serve `goto --spread` (points about a target) and `flock offset --pattern`
(a formation about the flock's reference). Which vehicle takes which point: `assign_slots`, the
nearest first, so that a group (or a formation changing shape) does not cross itself.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

from dialect import mavlink
from gcs.files.mission_item import GLOBAL_FRAMES, MissionItem

KEEP_OUT_M = 1.0  # the vehicles' SEP_KEEPOUT default: two points closer than this conflict
SPACING_M = 1.6  # the patterns' default spacing: the keep-out and room to move
PATTERNS = ("circle", "line", "grid")

Point = tuple[float, float, float]


def pattern_offsets(pattern: str, count: int, spacing_m: float = SPACING_M) -> list[Point]:
    """count offsets of a pattern, zero mean. ValueError for an unknown pattern, a count below 1
    or a spacing that is not positive."""
    if pattern not in PATTERNS:
        raise ValueError(f"pattern {pattern!r}: use one of {', '.join(PATTERNS)}")
    if count < 1:
        raise ValueError(f"a pattern needs at least one vehicle, got {count}")
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ValueError(f"spacing {spacing_m} m must be positive")
    if count == 1:
        return [(0.0, 0.0, 0.0)]
    if pattern == "circle":
        radius = spacing_m / (2.0 * math.sin(math.pi / count))
        return [
            (
                radius * math.cos(2 * math.pi * k / count),
                radius * math.sin(2 * math.pi * k / count),
                0.0,
            )
            for k in range(count)
        ]
    if pattern == "line":
        return [((0.0, (k - (count - 1) / 2) * spacing_m, 0.0)) for k in range(count)]
    side = math.ceil(math.sqrt(count))
    cells = [(-(k // side) * spacing_m, (k % side) * spacing_m) for k in range(count)]
    mean_n = sum(c[0] for c in cells) / count
    mean_e = sum(c[1] for c in cells) / count
    return [(n - mean_n, e - mean_e, 0.0) for n, e in cells]


def assign_slots(
    positions: Mapping[int, Sequence[float] | None], slots: Sequence[Point]
) -> dict[int, Point]:
    """Each vehicle its slot: the closest vehicle-slot pair first, then the closest of those left
    (a greedy matching: short moves, few crossings). Vehicles without a position take the slots
    left over, by system id. As many slots as vehicles."""
    ids = sorted(positions)
    if len(slots) != len(ids):
        raise ValueError(f"{len(slots)} slots for {len(ids)} vehicles")
    pairs = sorted(
        (math.dist(p, slot), i, k)
        for i in ids
        if (p := positions[i]) is not None
        for k, slot in enumerate(slots)
    )
    out: dict[int, Point] = {}
    taken: set[int] = set()
    for _d, i, k in pairs:
        if i not in out and k not in taken:
            out[i] = slots[k]
            taken.add(k)
    free = [slots[k] for k in range(len(slots)) if k not in taken]
    for i, slot in zip([i for i in ids if i not in out], free, strict=True):
        out[i] = slot
    return dict(sorted(out.items()))


def spread_points(
    center_ned_m: Sequence[float],
    ids: Sequence[int],
    pattern: str,
    spacing_m: float = SPACING_M,
    positions: Mapping[int, Sequence[float] | None] | None = None,
) -> dict[int, Point]:
    """Each vehicle's point of the pattern about center: the nearest to where it is
    (assign_slots), or by system id without positions."""
    c = tuple(float(v) for v in center_ned_m)
    offsets = pattern_offsets(pattern, len(ids), spacing_m)
    points = [(c[0] + o[0], c[1] + o[1], c[2] + o[2]) for o in offsets]
    return assign_slots({i: (positions or {}).get(i) for i in ids}, points)


def formation_offsets(
    positions: Mapping[int, Sequence[float] | None], pattern: str, spacing_m: float = SPACING_M
) -> dict[int, Point]:
    """A formation's zero-mean offsets, each vehicle the slot nearest to its place about the
    centroid of those whose position is known."""
    known = [p for p in positions.values() if p is not None]
    centre = [sum(c) / len(known) for c in zip(*known, strict=True)] if known else [0.0] * 3
    rel: dict[int, Sequence[float] | None] = {
        i: None if p is None else [a - b for a, b in zip(p, centre, strict=True)]
        for i, p in positions.items()
    }
    return assign_slots(rel, pattern_offsets(pattern, len(positions), spacing_m))


def conflicts(
    points: Mapping[int, Sequence[Sequence[float]]], keep_out_m: float = KEEP_OUT_M
) -> list[tuple[int, int, float]]:
    """Pairs of different vehicles sent to points closer than keep_out_m: (a, b, distance) with
    a < b, the closest pair of their points; points: per vehicle, every point it is sent to."""
    out = []
    for a, b in itertools.combinations(sorted(points), 2):
        dists = [math.dist(p, q) for p in points[a] for q in points[b]]
        if dists and min(dists) < keep_out_m:
            out.append((a, b, min(dists)))
    return out


_POSITIONAL = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LAND,
    }
)
_RELATIVE = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)


def mission_points(items: Sequence[MissionItem], origin: Any | None) -> list[Point]:
    """The arena NED points a mission sends a vehicle to: positional items in the local NED
    frame, and in global frames when the vehicle's origin (flightcore.geodesy.GeodeticOrigin) is
    known. Items at lat/lon 0 ("here") and NaN coordinates go nowhere in particular and are left
    out."""
    out: list[Point] = []
    for it in items:
        if it.command not in _POSITIONAL:
            continue
        x, y, z = it.params[4], it.params[5], it.params[6]
        if not all(math.isfinite(v) for v in (x, y, z)):
            continue
        if it.frame == mavlink.MAV_FRAME_LOCAL_NED:
            out.append((x, y, z))
        elif it.frame in GLOBAL_FRAMES and origin is not None and (x or y):
            n, e, _ = (float(v) for v in origin.to_ned(x, y, origin.alt_m))
            down = -z if it.frame in _RELATIVE else origin.alt_m - z
            out.append((n, e, down))
    return out


def conflict_text(found: list[tuple[int, int, float]], keep_out_m: float = KEEP_OUT_M) -> str:
    """One line naming the vehicles: 'vehicles 1 and 2 would be 0.00 m apart, ...'."""
    pairs = ", ".join(f"{a} and {b} ({d:.2f} m)" for a, b, d in found)
    return f"vehicles {pairs} would be closer than the keep-out {keep_out_m:g} m"
