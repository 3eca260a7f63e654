"""The MAVLink parameter protocol over a ParamRegistry: PARAM_REQUEST_LIST, PARAM_REQUEST_READ
(by name and by index), PARAM_SET. Every value is REAL32 (docs/mavlink_contract.md)."""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.params import ParamError, ParamRegistry
from dialect import mavlink

PARAM_TYPE = mavlink.MAV_PARAM_TYPE_REAL32


def _name(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


class ParamProtocol:
    """Answers parameter messages. on_changed(name, value) runs after an accepted PARAM_SET that
    changed a value (the vehicle persists the file there); on_refused(text) says why one was not
    accepted (STATUSTEXT)."""

    def __init__(
        self,
        registry: ParamRegistry,
        on_changed: Callable[[str, float], None],
        on_refused: Callable[[str], None],
        can_set: Callable[[str], str] | None = None,
    ) -> None:
        self._reg = registry
        self._on_changed = on_changed
        self._on_refused = on_refused
        # can_set(name) -> "" or the reason this parameter is locked right now
        self._can_set = can_set or (lambda _name: "")

    def value_message(self, mav: mavlink.MAVLink, name: str) -> mavlink.MAVLink_message:
        return mav.param_value_encode(
            name.encode("ascii"), self._reg[name], PARAM_TYPE, len(self._reg), self._reg.index(name)
        )

    def all_values(self, mav: mavlink.MAVLink) -> list[mavlink.MAVLink_message]:
        return [self.value_message(mav, name) for name in self._reg]

    def read(self, mav: mavlink.MAVLink, msg: mavlink.MAVLink_param_request_read_message):
        """PARAM_VALUE for the requested parameter, or None (refused, with a reason)."""
        try:
            if msg.param_index >= 0:
                name = self._reg.name_at(msg.param_index)
            else:
                name = _name(msg.param_id)
                self._reg.spec(name)
        except ParamError as exc:
            self._on_refused(str(exc))
            return None
        return self.value_message(mav, name)

    def set(self, mav: mavlink.MAVLink, msg: mavlink.MAVLink_param_set_message):
        """Apply a PARAM_SET; the PARAM_VALUE to answer with (the unchanged value when refused),
        or None for an unknown name (there is no value to echo)."""
        name = _name(msg.param_id)
        if name not in self._reg:
            self._on_refused(f"no parameter {name!r}")
            return None
        value = float(msg.param_value)
        locked = self._can_set(name)
        if locked:
            self._on_refused(f"{name} not set: {locked}")
            return self.value_message(mav, name)
        before = self._reg[name]
        try:
            if math.isnan(value):
                raise ParamError(f"{name}=NaN refused")
            self._reg.set(name, value)
        except ParamError as exc:
            self._on_refused(str(exc))
            return self.value_message(mav, name)
        if self._reg[name] != before:
            self._on_changed(name, self._reg[name])
        return self.value_message(mav, name)
