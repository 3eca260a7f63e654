"""Keyboard manual control: keys move virtual sticks; the GCS streams them as MANUAL_CONTROL.

    w / s   pitch forward / back        a / d   roll left / right
    q / e   yaw left / right            r / f   throttle up / down
    space   centre roll, pitch, yaw     x       quit (throttle is kept: no drop from the sky)

Pure: `apply_key(sticks, key)` returns the new sticks.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

STEP = 0.1
HELP = __doc__.split("\n\n")[1] if __doc__ else ""


@dataclass(frozen=True)
class Sticks:
    """x pitch (+forward), y roll (+right), r yaw (+clockwise) in -1..1; z throttle 0..1."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.5  # mid-stick: altitude hold in ALTCTL/POSCTL
    r: float = 0.0


def _clip(v: float, lo: float) -> float:
    return round(min(1.0, max(lo, v)), 6)


def apply_key(sticks: Sticks, key: str) -> Sticks | None:
    """New sticks after one key press, or None for quit. Unknown keys change nothing."""
    moves = {
        "w": ("x", STEP),
        "s": ("x", -STEP),
        "d": ("y", STEP),
        "a": ("y", -STEP),
        "e": ("r", STEP),
        "q": ("r", -STEP),
        "r": ("z", STEP),
        "f": ("z", -STEP),
    }
    if key == "x":
        return None
    if key == " ":
        return replace(sticks, x=0.0, y=0.0, r=0.0)
    if key in moves:
        axis, delta = moves[key]
        lo = 0.0 if axis == "z" else -1.0
        return replace(sticks, **{axis: _clip(getattr(sticks, axis) + delta, lo)})
    return sticks
