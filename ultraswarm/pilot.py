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

Steps: arm, disarm, takeoff (alt_m), hold (sim_s), goto (ned_m; spread, spacing_m, force,
wait), mission (waypoints_ned_m, or missions: one list per vehicle id; hold_s, force), velocity
(segments: [[vn, ve, vd, sim_s], ...], frame "ned" or "body"), stop_velocity, land, return, mode
(name), terminate, mute_heartbeat (sim_s), param (name, value; or values: {NAME = value}: PARAM_SET,
answered with the value), flock_offset (pattern and spacing_m, or offsets: one [n, e, d] per
vehicle id; reference, leader, yaw), flock_start (goal_ned_m), flock_goal (goal_ned_m; waits,
unless wait = false, until the centroid of the step's vehicles is within tolerance_m),
flock_stop, wait (until: "disarmed", "landed", "mode:NAME", "in_air", "reached:SEQ"; timeout_s
of sim time), task (one instance of the design method's waypoint or velocity task, flown in
OFFBOARD: see `_do_task`). A step may name its vehicles (vehicles = [1, 2]; default: all).
Every step fails loudly (PilotError with the vehicle's answer) rather than flying on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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


@dataclass(frozen=True)
class OffsetCommand:
    """A flock offset the pilot commanded (vehicle sim time s, MAV_CMD_US_FLOCK_OFFSET)."""

    t_s: float
    reference: int
    leader_sysid: int
    offset_ned_m: tuple[float, float, float]


@dataclass(frozen=True)
class TaskFlight:
    """One task instance a vehicle flew (design.tasks): which one, with what label (the
    controller, for the figures), and the episode's N steps on the vehicle's clock."""

    task: str
    seed: int
    instance: int
    instances: int
    speed_scale: float
    label: str
    start_s: float
    end_s: float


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
    offsets: dict[int, list[OffsetCommand]] = field(default_factory=dict)
    tasks: dict[int, list[TaskFlight]] = field(default_factory=dict)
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
                self.record.offsets,
                self.record.tasks,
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
            self.vehicles = [int(i) for i in step.get("vehicles", self.all_vehicles)]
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
        self.vehicles = list(self.all_vehicles)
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

    def _do_mode(self, step: dict[str, Any]) -> None:
        self.check(f"mode {step['name']}", self.fleet.set_mode(self.vehicles, step["name"]))

    def _do_goto(self, step: dict[str, Any]) -> None:
        target = tuple(float(v) for v in step["ned_m"])
        results = self.fleet.goto(
            self.vehicles,
            target,
            spread=step.get("spread"),
            spacing_m=float(step.get("spacing_m", 1.6)),
            force=bool(step.get("force", False)),
        )
        if step.get("expect") == "refused":
            lines = "; ".join(r.line() for r in results.values())
            self.record.log.append(f"goto (refusal expected): {lines}")
            if any(r.ok for r in results.values()):
                raise PilotError(f"goto was expected to be refused: {lines}")
            return
        self.check("goto", results)
        if not step.get("wait", True):
            return
        tol = float(step.get("tolerance_m", 0.3))
        points = {i: r.value for i, r in results.items()}
        self.wait_sim(
            lambda st: (
                st.pos_ned_m is not None
                and math.dist(st.pos_ned_m, points.get(st.sysid) or target) < tol
            ),
            float(step.get("timeout_s", 30.0)),
            f"goto {target}",
        )

    def _do_mission(self, step: dict[str, Any]) -> None:
        hold_s = float(step.get("hold_s", 0.0))
        acc_m = float(step.get("acceptance_m", 0.0))
        if "missions" in step:
            plans = {int(k): v for k, v in step["missions"].items()}
        else:
            plans = {i: step["waypoints_ned_m"] for i in self.vehicles}
        missions: dict[int, list[MissionItem]] = {}
        for i, plan in plans.items():
            points: list[tuple[float, float, float]] = []
            for p in plan:
                if len(p) != 3:
                    raise PilotError(
                        f"mission waypoint {p!r}: expected north, east, down in metres"
                    )
                points.append((float(p[0]), float(p[1]), float(p[2])))
            self.record.waypoints[i] = points
            missions[i] = [
                MissionItem(
                    mavlink.MAV_CMD_NAV_WAYPOINT,
                    mavlink.MAV_FRAME_LOCAL_NED,
                    (hold_s, acc_m, 0.0, math.nan, *p),
                )
                for p in points
            ]
        self.vehicles = sorted(missions)
        force = bool(step.get("force", False))
        self.check("mission upload", self.fleet.mission_upload_each(missions, force=force))
        self.check("mission start", self.fleet.mission_start(self.vehicles))
        active: set[int] = set()

        def complete(st: VehicleState) -> bool:
            # The last MISSION_ITEM_REACHED, or (should that one be lost on a faulty link) the
            # 1 Hz MISSION_CURRENT saying COMPLETE after it said ACTIVE for this mission.
            if st.mission_state == mavlink.MISSION_STATE_ACTIVE:
                active.add(st.sysid)
            return st.mission_reached_seq == len(missions[st.sysid]) - 1 or (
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

    def _do_param(self, step: dict[str, Any]) -> None:
        if "values" in step:
            values = {str(k): float(v) for k, v in step["values"].items()}
        else:
            values = {str(step["name"]): float(step["value"])}
        results = self.fleet.param_set_many(self.vehicles, values)
        self.check("param", results)
        for r in results.values():
            bad = [f"{n}: {e.status}" for n, e in (r.value or {}).items() if not e.ok]
            if bad:
                raise PilotError(f"param on vehicle {r.sysid}: " + ", ".join(bad))

    def _do_flock_offset(self, step: dict[str, Any]) -> None:
        offsets: dict[int, tuple[float, float, float]]
        if "offsets" in step:
            offsets = {
                int(k): (float(v[0]), float(v[1]), float(v[2])) for k, v in step["offsets"].items()
            }
        else:
            pattern, spacing = str(step["pattern"]), float(step.get("spacing_m", 1.6))
            offsets = self.fleet.formation_offsets(self.vehicles, pattern, spacing)
        reference = str(step.get("reference", "centroid"))
        leader = int(step.get("leader", 0))
        results = self.fleet.flock_offset(
            offsets,
            reference=reference,
            leader_sysid=leader,
            yaw_policy=str(step.get("yaw", "hold")),
            yaw_deg=float(step.get("yaw_deg", 0.0)),
            force=bool(step.get("force", False)),
        )
        self.check("flock offset", results)
        ref = 1 if reference == "leader" else 0
        for i, off in offsets.items():
            n, e, d = off
            self.record.offsets[i].append(
                OffsetCommand(self.sim_s(i), ref, leader if ref else 0, (n, e, d))
            )

    def _do_flock_start(self, step: dict[str, Any]) -> None:
        goal = step.get("goal_ned_m")
        self.check("flock start", self.fleet.flock_start(self.vehicles, goal))
        if goal is not None:
            self._wait_flock_at(step, goal)

    def _do_flock_goal(self, step: dict[str, Any]) -> None:
        goal = step["goal_ned_m"]
        self.check("flock goal", self.fleet.flock_goal(self.vehicles, goal))
        if step.get("wait", True):
            self._wait_flock_at(step, goal)

    def _wait_flock_at(self, step: dict[str, Any], goal: list[float]) -> None:
        """Until the centroid of the step's vehicles is within tolerance_m of the goal."""
        tol = float(step.get("tolerance_m", 0.3))
        goal_t = tuple(float(v) for v in goal)

        def arrived(_st: VehicleState) -> bool:
            pos = [self.fleet.state(i).pos_ned_m for i in self.vehicles]
            if any(p is None for p in pos):
                return False
            centroid = [sum(c) / len(pos) for c in zip(*pos, strict=True)]
            return math.dist(centroid, goal_t) < tol

        self.wait_sim(arrived, float(step.get("timeout_s", 60.0)), f"flock at {goal_t}")

    def _do_flock_stop(self, step: dict[str, Any]) -> None:
        self.check("flock stop", self.fleet.flock_stop(self.vehicles))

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

    def _do_task(self, step: dict[str, Any]) -> None:
        """Fly one instance of the design method's task (design.tasks.make_instances(seed,
        instances)[instance]) as design.evaluate does in-process, through the GCS: stream the
        instance's start (waypoint task, at its reference heading) or zero velocity, switch to
        OFFBOARD, let the vehicle settle settle_s, then the episode's N steps of sim time.
        Waypoint task: the position setpoint is the chain's next waypoint, moved on when the
        vehicle's reported position comes within the visit radius (the GCS sees the vehicle's
        estimate, not truth). Velocity task: the commanded velocity's schedule, each hold sent
        when its time comes on the vehicle's clock. The criteria score what truth says
        (ultraswarm.criteria task_waypoints, task_fitness)."""
        from design.tasks import VISIT_RADIUS_M, TaskConfig, make_instances

        task = str(step.get("task", ""))
        seed, index, count = (
            int(step.get("seed", 0)),
            int(step.get("instance", 0)),
            int(step.get("instances", 1)),
        )
        if not 0 <= index < count:
            raise PilotError(f"task instance {index} is not in 0..{count - 1}")
        scale = float(step.get("speed_scale", 1.0))
        try:
            inst = make_instances(TaskConfig(task, speed_scale=scale), seed, count)
        except ValueError as exc:
            raise PilotError(f"task: {exc}") from None
        cfg = inst.config
        yaw = float(inst.yaw_ref_rad[index])
        start = [float(v) for v in inst.start_ned_m[index]]
        if task == "waypoint":
            assert inst.waypoints is not None
            chain = [(float(p[0]), float(p[1]), float(p[2])) for p in inst.waypoints[index]]
            for i in self.vehicles:
                self.record.waypoints[i] = chain
            self.fleet.start_position(self.vehicles, start, yaw)
        else:
            self.fleet.start_velocity(self.vehicles, (0.0, 0.0, 0.0))
        self.sleep_sim(0.3)  # setpoints must be streaming before offboard engages
        self.check("mode OFFBOARD", self.fleet.set_mode(self.vehicles, "OFFBOARD"))
        self.sleep_sim(float(step.get("settle_s", 2.0)))
        t0 = {i: self.sim_s(i) for i in self.vehicles}
        duration_s = cfg.n_steps * cfg.dt_s
        if task == "waypoint":
            nxt = {i: 0 for i in self.vehicles}
            for i in self.vehicles:
                self.fleet.start_position([i], chain[0], yaw)

            def advance(st: VehicleState) -> bool:
                i = st.sysid
                near = st.pos_ned_m is not None and (
                    math.dist(st.pos_ned_m, chain[nxt[i]]) <= VISIT_RADIUS_M
                )
                if near and nxt[i] < len(chain) - 1:
                    nxt[i] += 1
                    self.fleet.start_position([i], chain[nxt[i]], yaw)
                return (st.vehicle_time_s or 0.0) >= t0[i] + duration_s

            self.wait_sim(advance, duration_s + 30.0, "the task's episode")
        else:
            assert inst.commands is not None
            cmds = inst.commands[index]
            edges = [0, *np.flatnonzero(np.any(np.diff(cmds, axis=0) != 0, axis=1)) + 1]
            for a, b in zip(edges, [*edges[1:], cfg.n_steps], strict=True):
                v = (float(cmds[a, 0]), float(cmds[a, 1]), float(cmds[a, 2]))
                self.fleet.start_velocity(self.vehicles, v)
                begun = {i: self.sim_s(i) for i in self.vehicles}
                end_s = {i: t0[i] + b * cfg.dt_s for i in self.vehicles}

                def held(st: VehicleState, end_s: dict[int, float] = end_s) -> bool:
                    return (st.vehicle_time_s or 0.0) >= end_s[st.sysid]

                self.wait_sim(held, duration_s + 30.0, "the task's velocity schedule")
                for i in self.vehicles:
                    self.record.velocity_cmds[i].append((begun[i], self.sim_s(i), v, "ned"))
        label = str(step.get("label", ""))
        for i in self.vehicles:
            self.record.tasks[i].append(
                TaskFlight(task, seed, index, count, scale, label, t0[i], self.sim_s(i))
            )
        # The vehicle holds where the episode left it: a position setpoint there (the last
        # stream stops), so the next step starts from a hover.
        for i in self.vehicles:
            here = self.fleet.state(i).pos_ned_m
            self.fleet.stop_streams([i], "velocity")
            if here is not None:
                self.fleet.start_position([i], here)
