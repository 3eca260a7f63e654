"""Per-vehicle outcomes of GCS requests."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from dialect import mavlink


@dataclass(frozen=True)
class VehicleResult:
    """What one vehicle answered to one request.

    status: the MAV_RESULT / MAV_MISSION_RESULT name without its prefix (ACCEPTED, DENIED, ...),
    or TIMEOUT, NO_LINK, REJECTED (the vehicle answered but not what was asked), ERROR.
    attempts: sends made (1 + retries used). elapsed_s: GCS wall time from first send to answer.
    value: the request's payload answer (a parameter value, a downloaded mission, ...).
    """

    sysid: int
    ok: bool
    status: str
    attempts: int = 1
    elapsed_s: float = 0.0
    detail: str = ""
    value: Any = None

    def line(self) -> str:
        """One human line: 'vehicle 3: ACCEPTED (1 attempt, 0.012 s)'."""
        tries = f"{self.attempts} attempt" + ("" if self.attempts == 1 else "s")
        extra = f" {self.detail}" if self.detail else ""
        return f"vehicle {self.sysid}: {self.status} ({tries}, {self.elapsed_s:.3f} s){extra}"


def all_ok(results: dict[int, VehicleResult]) -> bool:
    return bool(results) and all(r.ok for r in results.values())


def result_name(value: int, enum: str = "MAV_RESULT") -> str:
    """The name of a MAV_RESULT (or another result enum's) value without its prefix, as
    VehicleResult.status holds it; the number itself if the dialect does not know it."""
    entry = mavlink.enums[enum].get(value)
    if entry is None:
        return str(value)
    return entry.name.removeprefix(enum + "_").removeprefix("MAV_MISSION_")
