"""The regression pilot: flies a scenario's `[flight]` steps through the GCS fleet library, as a
person at the ground station would, and records what it asked for and when (vehicle sim time).

    [flight]
    vehicles = "all"             # or a list of system ids
    [[flight.step]]
    do = "arm"                   # retried until accepted (prearm checks pass) or timeout_s
    [[flight.step]]
    do = "takeoff"
    alt_m = 1.5
    [[flight.step]]
    do = "hold"
    sim_s = 10
    mark = "hold"                # names the sim-time window for the criteria

Steps: arm, disarm, takeoff (alt_m), hold (sim_s), goto (ned_m), mission (waypoints_ned_m,
hold_s, plan), velocity (segments: [[vn, ve, vd, sim_s], ...], frame "ned" or "body"),
stop_velocity, land, return, mode (name), param (name, value: PARAM_SET, answered with the value),
terminate, mute_heartbeat (sim_s), wait (until: "disarmed", "landed", "mode:NAME", "in_air",
"reached:SEQ"; timeout_s of sim time).
Every step fails loudly (PilotError with the vehicle's answer) rather than flying on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from dialect import mavlink
from gcs.files.mission_item import MissionItem
from gcs.fleet import Fleet
from gcs.results import VehicleResult
from gcs.vehicle_state import VehicleState

WALL_GUARD_S = 300.0  # no step may take longer than this on the wall clock, whatever sim time does


class PilotError(RuntimeError):
    pass


@dataclass
class Window:
    name: str
    start_s: float
    end_s: float = math.nan


@dataclass
class FlightRecord:
    """What the pilot did, on each vehicle's clock (sim seconds since the world started)."""

    windows: dict[int, list[Window]] = field(default_factory=dict)
    velocity_cmds: dict[int, list[tuple[float, float, tuple[float, float, float], str]]] = field(
        default_factory=dict
    )  # (start_s, end_s, velocity, frame)
    waypoints: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    statustexts: dict[int, list[tuple[float, str]]] = field(default_factory=dict)
    mode_changes: dict[int, list[tuple[float, str]]] = field(default_factory=dict)
    reached: dict[int, list[tuple[float, int]]] = field(default_factory=dict)
    log: list[str] = field(default_factory=list)

    def window(self, sysid: int, name: str) -> Window:
        for w in self.windows.get(sysid, []):
            if w.name == name:
                return w
        raise KeyError(f"vehicle {sysid} has no window {name!r}")


class Pilot:
    def __init__(self, fleet: Fleet, vehicles: list[int], say: Callable[[str], None] = print):
        self.fleet = fleet
        self.all_vehicles = list(vehicles)  # whose events are followed
        self.vehicles = list(vehicles)  # whom the current step flies
        self.record = FlightRecord()
        self.say = say
        self._last_text: dict[int, object] = {}  # the newest STATUSTEXT already recorded
        for i in vehicles:
            for d in (
                self.record.windows,
                self.record.velocity_cmds,
                self.record.waypoints,
                self.record.statustexts,
                self.record.mode_changes,
                self.record.reached,
            ):
                d.setdefault(i, [])

    # ---- time -----------------------------------------------------------------------------
    def sim_s(self, sysid: int) -> float:
        t = self.fleet.state(sysid).vehicle_time_s
        return math.nan if t is None else t

    def _poll_events(self) -> None:
        for i in self.all_vehicles:
            st = self.fleet.state(i)
            t = self.sim_s(i)
            texts = list(st.statustexts)  # a bounded deque: find where we left off by identity
            last = self._last_text.get(i)
            first_new = next((k + 1 for k in range(len(texts) - 1, -1, -1) if texts[k] is last), 0)
            if texts:
                self._last_text[i] = texts[-1]
            for s in texts[first_new:]:
                self.record.statustexts[i].append((t, s.text))
                self.say(f"  [{i}] {t:7.2f} s  {s.severity_name}: {s.text}")
            changes = self.record.mode_changes[i]
            if not changes or changes[-1][1] != st.mode_name:
                changes.append((t, st.mode_name))
            reached = self.record.reached[i]
            seq = st.mission_reached_seq
            if seq is not None and (not reached or reached[-1][1] != seq):
                reached.append((t, seq))

    def wait_sim(
        self, predicate: Callable[[VehicleState], bool], timeout_sim_s: float, what: str
    ) -> None:
        """Until predicate holds on every vehicle, or timeout_sim_s of vehicle time passes."""
        start = {i: self.sim_s(i) for i in self.vehicles}
        wall0 = time.monotonic()
        while True:
            self._poll_events()
            pending = [i for i in self.vehicles if not predicate(self.fleet.state(i))]
            if not pending:
                return
            late = [i for i in pending if self.sim_s(i) - start[i] > timeout_sim_s]
            if late or time.monotonic() - wall0 > WALL_GUARD_S:
                states = ", ".join(
                    f"{i}: mode {self.fleet.state(i).mode_name}, "
                    f"armed {self.fleet.state(i).armed}, "
                    f"pos {self.fleet.state(i).pos_ned_m}"
                    for i in pending
                )
                raise PilotError(f"{what} not reached within {timeout_sim_s:g} s sim ({states})")
            time.sleep(0.01)

    def sleep_sim(self, sim_s: float) -> None:
        target = {i: self.sim_s(i) + sim_s for i in self.vehicles}
        self.wait_sim(
            lambda st: (st.vehicle_time_s or 0.0) >= target[st.sysid],
            sim_s + 30.0,
            f"{sim_s:g} s of sim time",
        )

    # ---- steps ----------------------------------------------------------------------------
    def check(self, what: str, results: dict[int, VehicleResult]) -> None:
        for r in results.values():
            self.record.log.append(f"{what}: {r.line()}")
        bad = [r for r in results.values() if not r.ok]
        if bad:
            raise PilotError(f"{what}: " + "; ".join(r.line() for r in bad))

    def _wait_clocks(self, timeout_wall_s: float = 30.0) -> None:
        """Every step measures sim time on the vehicles' own clocks: wait until each has told us
        its time (SYSTEM_TIME comes from boot)."""
        deadline = time.monotonic() + timeout_wall_s
        while any(math.isnan(self.sim_s(i)) for i in self.vehicles):
            if time.monotonic() > deadline:
                silent = [i for i in self.vehicles if math.isnan(self.sim_s(i))]
                raise PilotError(f"vehicle(s) {silent} sent no time within {timeout_wall_s:g} s")
            time.sleep(0.01)

    def fly(self, steps: list[dict[str, Any]]) -> FlightRecord:
        self._wait_clocks()
        for k, step in enumerate(steps):
            do = step.get("do")
            handler = getattr(self, f"_do_{do}", None)
            if handler is None:
                raise PilotError(f"step {k}: unknown action {do!r}")
            mark = step.get("mark")
            t0 = {i: self.sim_s(i) for i in self.vehicles}
            self.say(
                f"step {k}: {do} "
                + ", ".join(f"{key}={v}" for key, v in step.items() if key not in ("do", "mark"))
            )
            handler(step)
            self._poll_events()
            if mark:
                for i in self.vehicles:
                    self.record.windows[i].append(Window(mark, t0[i], self.sim_s(i)))
        return self.record

    def _do_arm(self, step: dict[str, Any]) -> None:
        timeout = float(step.get("timeout_s", 30.0))
        pending = list(self.vehicles)
        start = {i: self.sim_s(i) for i in self.vehicles}
        while pending:
            results = self.fleet.arm(pending)
            pending = [i for i, r in results.items() if not r.ok]
            for i in pending:
                if self.sim_s(i) - start[i] > timeout:
                    self.check("arm", {i: results[i]})
            if pending:
                self.sleep_sim(1.0)

    def _do_disarm(self, step: dict[str, Any]) -> None:
        self.check("disarm", self.fleet.disarm(self.vehicles, force=bool(step.get("force"))))

    def _do_takeoff(self, step: dict[str, Any]) -> None:
        alt = float(step["alt_m"])
        self.check("takeoff", self.fleet.takeoff(self.vehicles, alt))
        tol = float(step.get("tolerance_m", 0.1))
        self.wait_sim(
            lambda st: (
                st.rel_alt_m is not None
                and abs(st.rel_alt_m - alt) < tol
                and st.mode_name != "TAKEOFF"
            ),
            float(step.get("timeout_s", 30.0)),
            f"takeoff to {alt} m",
        )

    def _do_hold(self, step: dict[str, Any]) -> None:
        self.sleep_sim(float(step["sim_s"]))

    def _do_param(self, step: dict[str, Any]) -> None:
        name, value = str(step["name"]), float(step["value"])
        self.check(f"param {name}={value:g}", self.fleet.param_set(self.vehicles, name, value))

    def _do_mode(self, step: dict[str, Any]) -> None:
        self.check(f"mode {step['name']}", self.fleet.set_mode(self.vehicles, step["name"]))

    def _do_goto(self, step: dict[str, Any]) -> None:
        target = tuple(float(v) for v in step["ned_m"])
        results = self.fleet.goto(self.vehicles, target)
        if step.get("expect") == "refused":
            self.record.log.append(
                "goto (refusal expected): " + "; ".join(r.line() for r in results.values())
            )
            return
        self.check("goto", results)
        tol = float(step.get("tolerance_m", 0.3))
        self.wait_sim(
            lambda st: st.pos_ned_m is not None and math.dist(st.pos_ned_m, target) < tol,
            float(step.get("timeout_s", 30.0)),
            f"goto {target}",
        )

    def _do_mission(self, step: dict[str, Any]) -> None:
        hold_s = float(step.get("hold_s", 0.0))
        acc_m = float(step.get("acceptance_m", 0.0))
        points: list[tuple[float, float, float]] = []
        for p in step["waypoints_ned_m"]:
            if len(p) != 3:
                raise PilotError(f"mission waypoint {p!r}: expected north, east, down in metres")
            points.append((float(p[0]), float(p[1]), float(p[2])))
        items = [
            MissionItem(
                mavlink.MAV_CMD_NAV_WAYPOINT,
                mavlink.MAV_FRAME_LOCAL_NED,
                (hold_s, acc_m, 0.0, math.nan, *p),
            )
            for p in points
        ]
        for i in self.vehicles:
            self.record.waypoints[i] = [(p[0], p[1], p[2]) for p in points]
        self.check("mission upload", self.fleet.mission_upload(self.vehicles, items))
        self.check("mission start", self.fleet.mission_start(self.vehicles))
        last = len(items) - 1
        active: set[int] = set()

        def complete(st: VehicleState) -> bool:
            # The last MISSION_ITEM_REACHED, or (should that one be lost on a faulty link) the
            # 1 Hz MISSION_CURRENT saying COMPLETE after it said ACTIVE for this mission.
            if st.mission_state == mavlink.MISSION_STATE_ACTIVE:
                active.add(st.sysid)
            return st.mission_reached_seq == last or (
                st.sysid in active and st.mission_state == mavlink.MISSION_STATE_COMPLETE
            )

        self.wait_sim(complete, float(step.get("timeout_s", 120.0)), "mission complete")

    def _do_velocity(self, step: dict[str, Any]) -> None:
        frame = step.get("frame", "ned")
        for seg in step["segments"]:
            vn, ve, vd, dur = (float(v) for v in seg)
            t0 = {i: self.sim_s(i) for i in self.vehicles}
            started = self.fleet.start_velocity(self.vehicles, (vn, ve, vd), frame=frame)
            if sorted(started) != sorted(self.vehicles):
                raise PilotError(f"velocity stream not started for {self.vehicles}: {started}")
            if step.get("offboard", True) and not self.record.velocity_cmds[self.vehicles[0]]:
                self.sleep_sim(0.3)  # setpoints must be streaming before offboard engages
                self.check("mode OFFBOARD", self.fleet.set_mode(self.vehicles, "OFFBOARD"))
            self.sleep_sim(dur)
            for i in self.vehicles:
                self.record.velocity_cmds[i].append((t0[i], self.sim_s(i), (vn, ve, vd), frame))

    def _do_stop_velocity(self, step: dict[str, Any]) -> None:
        self.fleet.stop_streams(self.vehicles, "velocity")

    def _do_land(self, step: dict[str, Any]) -> None:
        self.check("land", self.fleet.land(self.vehicles))
        if step.get("wait", True):
            self.wait_sim(
                lambda st: not st.armed, float(step.get("timeout_s", 60.0)), "landed and disarmed"
            )

    def _do_return(self, step: dict[str, Any]) -> None:
        self.check("return", self.fleet.return_to_launch(self.vehicles))
        if step.get("wait", True):
            self.wait_sim(
                lambda st: not st.armed,
                float(step.get("timeout_s", 90.0)),
                "returned, landed and disarmed",
            )

    def _do_terminate(self, step: dict[str, Any]) -> None:
        self.check(
            "terminate",
            self.fleet.command_long(self.vehicles, mavlink.MAV_CMD_DO_FLIGHTTERMINATION, (1.0,)),
        )

    def _do_mute_heartbeat(self, step: dict[str, Any]) -> None:
        self.fleet.heartbeat_enabled = False
        try:
            self.sleep_sim(float(step["sim_s"]))
        finally:
            self.fleet.heartbeat_enabled = True

    def _do_wait(self, step: dict[str, Any]) -> None:
        until = str(step["until"])
        timeout = float(step.get("timeout_s", 60.0))
        if until == "disarmed":
            pred: Callable[[VehicleState], bool] = lambda st: not st.armed  # noqa: E731
        elif until == "landed":
            pred = lambda st: st.landed_state == "ON_GROUND"  # noqa: E731
        elif until == "in_air":
            pred = lambda st: st.landed_state == "IN_AIR"  # noqa: E731
        elif until.startswith("mode:"):
            name = until.removeprefix("mode:")
            pred = lambda st: st.mode_name == name  # noqa: E731
        elif until.startswith("text:"):
            words = until.removeprefix("text:").lower()
            pred = lambda st: any(words in s.text.lower() for s in st.statustexts)  # noqa: E731
        else:
            raise PilotError(f"wait: unknown condition {until!r}")
        self.wait_sim(pred, timeout, until)
