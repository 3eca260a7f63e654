"""A ground station scripted on simulated time: MAVLink commands at set instants, sent through the
lockstep's MAVLink path (the relay's), which reaches a vehicle before its next HAL frame whether
its autopilot is a process or runs in-process. So a flight it commands is the same in every mode
and at any speed (the equality tests and the benchmarks use it; a real GCS's timing depends on
the wall clock).

    gcs = ScriptedTakeoff(alt_m=1.5)
    sitl.run(on_frame=gcs)          # or run_lockstep(..., on_frame=lambda w: gcs(w, link))
"""

from __future__ import annotations

from dataclasses import dataclass

import dialect
from dialect import mavlink
from sitl.lockstep import Lockstep
from sitl.world import World

GCS_SYSID, GCS_COMPID = 246, 191


@dataclass
class ScriptedTakeoff:
    """Heartbeats at 1 Hz; arm requests to every vehicle at each of arm_at_s; a take-off to
    alt_m at takeoff_s. Called after every frame (Sitl.run's on_frame)."""

    alt_m: float = 1.5
    arm_at_s: tuple[float, ...] = (2.0, 3.0, 4.0)
    takeoff_s: float = 4.5

    def __post_init__(self) -> None:
        self._mav = dialect.codec(GCS_SYSID, GCS_COMPID)

    def __call__(self, world: World, link: Lockstep) -> None:
        t_ms = world.t_us // 1000
        mav = self._mav
        packets: list[tuple[int, bytes]] = []
        for sysid in world.vehicles:
            msgs: list[mavlink.MAVLink_message] = []
            if t_ms % 1000 == 0:
                msgs.append(
                    mav.heartbeat_encode(
                        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                        mavlink.MAV_STATE_ACTIVE,
                    )
                )  # fmt: skip
            if t_ms in (round(t * 1000) for t in self.arm_at_s):
                msgs.append(
                    mav.command_long_encode(
                        sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
                    )
                )
            if t_ms == round(self.takeoff_s * 1000):
                msgs.append(
                    mav.command_long_encode(
                        sysid, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, self.alt_m
                    )
                )
            packets += [(sysid, m.pack(mav)) for m in msgs]
        if packets:
            link.send_mavlink(packets)
