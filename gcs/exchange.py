"""What a request-reply protocol (gcs/mission_protocol.py, gcs/param_protocol.py) needs of the
fleet that runs it: a packer, an inbox per vehicle, the clock and the retry policy.

Typed structurally, so the protocols depend on this small interface and the fleet (gcs/fleet.py,
which offers them as methods) on the protocols, never the other way round.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol


class Inbox(Protocol):
    """Messages from one vehicle, of the types subscribed to, and a way to send it more."""

    def send(self, msg: Any) -> None: ...

    def get(self, timeout_s: float) -> Any | None: ...

    def expect(self, predicate: Callable[[Any], bool], timeout_s: float) -> Any | None: ...

    def __enter__(self) -> Inbox: ...

    def __exit__(self, *exc: object) -> None: ...


class Exchange(Protocol):
    """sysid: our own system id; timeout_s per attempt and retries after a timeout, the
    defaults a protocol step uses; clock() in seconds (monotonic)."""

    sysid: int
    timeout_s: float
    retries: int
    clock: Callable[[], float]

    @property
    def mav(self) -> Any: ...

    def autopilot_compid(self, sysid: int) -> int: ...

    def subscribe(self, sysid: int | None = None, types: Iterable[str] | None = None) -> Inbox: ...
