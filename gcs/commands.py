"""What each `ultraswarm gcs` command does, for the one-shot CLI and the shell alike.

`GcsSession.run(args)` takes the parsed arguments of one command and returns an exit status:
0 when every targeted vehicle succeeded, 1 otherwise. All output goes to `out`.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import select
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from gcs.conditions import parse_condition
from gcs.files import (
    FileFormatError,
    ParamFile,
    load_mission,
    load_params,
    mission_from_items,
    save_mission,
)
from gcs.files.params_file import diff_params, save_params
from gcs.fleet import Fleet
from gcs.manual_keys import HELP as MANUAL_HELP
from gcs.manual_keys import Sticks, apply_key
from gcs.results import VehicleResult, all_ok
from gcs.status_table import format_table

HEARTBEAT_PERIOD_S = 1.1  # a vehicle's 1 Hz HEARTBEAT period, plus margin
STATUSTEXT_GRACE_S = 0.1  # a refusal's STATUSTEXT may trail its COMMAND_ACK
STREAM_LEAD_S = 0.5  # setpoints streamed before asking for OFFBOARD (PX4: >= 2 Hz, 2 samples)
ECHO_TOL_MPS = 0.05


def per_vehicle_path(path: Path, sysid: int, many: bool) -> Path:
    """path itself for one vehicle; NAME-<sysid>.ext when several vehicles share one name."""
    return path.with_name(f"{path.stem}-{sysid}{path.suffix}") if many else path


class GcsSession:
    """A fleet plus the command handlers and their output."""

    def __init__(self, fleet: Fleet, out: TextIO | None = None, default_target: str = "all"):
        self.fleet = fleet
        self.out = out or sys.stdout
        self.target = default_target
        self.shell_mode = False
        self.param_names: set[str] = set()  # for shell completion
        self._command_t_s = fleet.clock()

    def say(self, text: str) -> None:
        print(text, file=self.out, flush=True)

    def report(self, results: dict[int, VehicleResult], what: str = "") -> int:
        """One line per vehicle; for a vehicle that failed, the STATUSTEXTs it sent since the
        command began (its reason, e.g. 'OFFBOARD refused: no setpoint stream')."""
        if not results:
            self.say(f"{what}: no vehicles targeted" if what else "no vehicles targeted")
            return 1
        failed = [r.sysid for r in results.values() if not r.ok and r.status != "NO_LINK"]
        if failed:
            time.sleep(STATUSTEXT_GRACE_S)
        for r in results.values():
            self.say(f"{what + ' ' if what else ''}{r.line()}")
            if r.sysid in failed:
                for text in self._texts_since_command(r.sysid):
                    self.say(f"  vehicle {r.sysid} says: [{text.severity_name}] {text.text}")
        return 0 if all_ok(results) else 1

    def _texts_since_command(self, sysid: int) -> list[Any]:
        try:
            texts = list(self.fleet.state(sysid).statustexts)
        except KeyError:
            return []
        return [t for t in texts if t.rx_time_s >= self._command_t_s]

    # ---- dispatch ------------------------------------------------------------------------------
    def await_targets(self, target: str, count: int, timeout_s: float) -> None:
        """Give discovery time. For 'all': until `count` vehicles are heard and at least one
        heartbeat period (1.1 s) has passed — vehicles beat at 1 Hz, so by then every one on the
        link has been heard, not just the first. For named vehicles: until each is heard.
        Never longer than timeout_s; vehicles still unheard then report NO_LINK."""
        start = time.monotonic()
        deadline = start + timeout_s
        if target.strip().lower() == "all":
            settle = start + min(HEARTBEAT_PERIOD_S, timeout_s)
            while time.monotonic() < deadline and (
                len(self.fleet.vehicles()) < count or time.monotonic() < settle
            ):
                time.sleep(0.02)
            return
        wanted = set(self.fleet.resolve_targets(target))
        while time.monotonic() < deadline and not wanted <= set(self.fleet.vehicles()):
            time.sleep(0.02)

    def run(self, args: argparse.Namespace) -> int:
        target = getattr(args, "target_override", None) or self.target
        handler = getattr(self, "cmd_" + args.command.replace("-", "_"))
        self._command_t_s = self.fleet.clock()
        try:
            return handler(args, target)
        except FileFormatError as exc:
            self.say(f"error: {exc} (nothing was sent)")
            return 1
        except (ValueError, LookupError) as exc:
            self.say(f"error: {exc}")
            return 1

    # ---- simple commands -----------------------------------------------------------------------
    def cmd_status(self, args: argparse.Namespace, target: str) -> int:
        ids = set(self.fleet.resolve_targets(target))
        n = 0
        while True:
            states = {s: st for s, st in self.fleet.states().items() if s in ids}
            if args.watch and n:
                tty = getattr(self.out, "isatty", lambda: False)()
                # On a terminal the table redraws in place; in a log, tables follow each other.
                self.say("\x1b[H\x1b[2J" if tty else "")
            self.say(format_table(states, time.monotonic()))
            n += 1
            if not args.watch or (args.count is not None and n >= args.count):
                return 0 if states else 1
            time.sleep(args.period)

    def cmd_arm(self, args: argparse.Namespace, target: str) -> int:
        return self.report(self.fleet.arm(target, force=args.force), "arm")

    def cmd_disarm(self, args: argparse.Namespace, target: str) -> int:
        return self.report(self.fleet.disarm(target, force=args.force), "disarm")

    def cmd_mode(self, args: argparse.Namespace, target: str) -> int:
        return self.report(self.fleet.set_mode(target, args.name), f"mode {args.name}")

    def cmd_signing(self, args: argparse.Namespace, target: str) -> int:
        enable = args.action == "setup"
        return self.report(self.fleet.setup_signing(target, enable), f"signing {args.action}")

    def cmd_takeoff(self, args: argparse.Namespace, target: str) -> int:
        return self.report(self.fleet.takeoff(target, args.alt_m), "takeoff")

    def cmd_land(self, args: argparse.Namespace, target: str) -> int:
        return self.report(self.fleet.land(target), "land")

    def cmd_return(self, args: argparse.Namespace, target: str) -> int:
        return self.report(self.fleet.return_to_launch(target), "return")

    def cmd_goto(self, args: argparse.Namespace, target: str) -> int:
        yaw = None if args.yaw_deg is None else math.radians(args.yaw_deg)
        pos = (args.north_m, args.east_m, args.down_m)
        return self.report(self.fleet.goto(target, pos, yaw), "goto")

    # ---- streams -------------------------------------------------------------------------------
    def cmd_velocity(self, args: argparse.Namespace, target: str) -> int:
        if args.values == ["stop"]:
            self.fleet.stop_streams(target, "velocity")
            self.say("velocity stream stopped")
            return 0
        if len(args.values) != 3:
            raise ValueError("velocity needs VN VE VD (m/s) or 'stop'")
        v = [float(x) for x in args.values]
        yaw_rate = None if args.yaw_rate_degps is None else math.radians(args.yaw_rate_degps)
        ids = self.fleet.start_velocity(target, v, yaw_rate, args.frame)
        if not ids:
            self.say("velocity: no vehicles targeted")
            return 1
        hz = 1.0 / self.fleet.stream_period_s
        self.say(f"velocity {v} m/s ({args.frame}) streaming at {hz:.0f} Hz to {ids}")
        status = 0
        if args.mode:
            time.sleep(STREAM_LEAD_S)  # the vehicle enters OFFBOARD only once setpoints flow
            status |= self.report(self.fleet.set_mode(ids, args.mode), f"mode {args.mode}")
        speed = math.dist(v, (0.0, 0.0, 0.0))

        def following(st: Any) -> bool:
            # The vehicle echoes the setpoint it follows as POSITION_TARGET_LOCAL_NED. In the
            # body frame only the speed survives the rotation to NED.
            m = st.last_messages.get("POSITION_TARGET_LOCAL_NED")
            if m is None or m.get_srcSystem() != st.sysid:
                return False
            if args.frame == "ned":
                return math.dist((m.vx, m.vy, m.vz), v) <= ECHO_TOL_MPS
            return abs(math.dist((m.vx, m.vy, m.vz), (0.0, 0.0, 0.0)) - speed) <= ECHO_TOL_MPS

        echo = self.fleet.wait_until(
            ids,
            following,
            self.fleet.timeout_s * (self.fleet.retries + 1),
            "setpoint echoed",
            "FOLLOWING",
        )
        for sysid, r in echo.items():
            if not r.ok:
                mode = self.fleet.state(sysid).mode_name
                echo[sysid] = VehicleResult(
                    sysid,
                    False,
                    "NOT_FOLLOWING",
                    1,
                    r.elapsed_s,
                    f"streaming, but the vehicle ({mode}) does not echo it; OFFBOARD needed?",
                )
        status |= self.report(echo, "velocity")
        duration = (
            args.duration if args.duration is not None else (None if self.shell_mode else 5.0)
        )
        if duration is not None:
            try:
                time.sleep(duration)
            finally:
                self.fleet.stop_streams(ids, "velocity")
                sent = {s: self.fleet.stream_sent.get((s, "velocity"), 0) for s in ids}
                self.say(f"velocity stream stopped after {duration:g} s; setpoints sent {sent}")
        return status

    def cmd_manual(self, args: argparse.Namespace, target: str) -> int:
        if not sys.stdin.isatty():
            raise ValueError("manual needs a keyboard on a terminal")
        import termios
        import tty

        sticks = Sticks()
        ids = self.fleet.start_manual(target, sticks.x, sticks.y, sticks.z, sticks.r)
        if not ids:
            self.say("manual: no vehicles targeted")
            return 1
        status = 0
        if args.mode:
            status = self.report(self.fleet.set_mode(ids, args.mode), f"mode {args.mode}")
        fd = sys.stdin.fileno()
        saved = termios.tcgetattr(fd)
        try:
            # Key by key from here on; TCSANOW, not the default TCSAFLUSH, so that keys typed
            # while the help prints are not thrown away. Help only once keys are read.
            tty.setcbreak(fd, termios.TCSANOW)
            self.say(MANUAL_HELP)
            while True:
                readable, _, _ = select.select([fd], [], [], 0.5)
                if not readable:
                    continue
                new = apply_key(sticks, os.read(fd, 1).decode(errors="ignore").lower())
                if new is None:
                    break
                sticks = new
                self.fleet.start_manual(ids, sticks.x, sticks.y, sticks.z, sticks.r)
                print(
                    f"\rx {sticks.x:+.1f} y {sticks.y:+.1f} z {sticks.z:.1f} r {sticks.r:+.1f}   ",
                    end="",
                    file=self.out,
                    flush=True,
                )
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            self.fleet.stop_streams(ids, "manual")
            self.say("\nmanual control stopped")
        return status

    # ---- missions ------------------------------------------------------------------------------
    def cmd_mission(self, args: argparse.Namespace, target: str) -> int:
        if args.action == "upload":
            mission = load_mission(args.file)  # raises before anything is sent
            self.say(f"{args.file}: {len(mission.items)} items")
            return self.report(self.fleet.mission_upload(target, mission.items), "upload")
        if args.action == "download":
            results = self.fleet.mission_download(target)
            many = len(results) > 1
            for sysid, r in results.items():
                if r.ok:
                    path = per_vehicle_path(args.file, sysid, many)
                    save_mission(mission_from_items(r.value), path)
                    results[sysid] = VehicleResult(
                        r.sysid,
                        r.ok,
                        r.status,
                        r.attempts,
                        r.elapsed_s,
                        f"{r.detail} -> {path}",
                        r.value,
                    )
            return self.report(results, "download")
        if args.action == "start":
            return self.report(self.fleet.mission_start(target), "mission start")
        return self.report(self.fleet.mission_clear(target), "mission clear")

    # ---- parameters ----------------------------------------------------------------------------
    def cmd_param(self, args: argparse.Namespace, target: str) -> int:
        action = args.action
        if action == "get":
            return self.report(self.fleet.param_get(target, args.name), "param get")
        if action == "set":
            return self.report(self.fleet.param_set(target, args.name, args.value), "param set")
        if action == "load":
            pf = load_params(args.file)  # raises before anything is sent
            self.say(f"{args.file}: {len(pf.values)} parameters ({pf.fmt} format)")
            results = self.fleet.param_set_many(target, pf.values)
            for r in results.values():
                for name, each in (r.value or {}).items():
                    if not each.ok:
                        self.say(f"  vehicle {r.sysid}: {name}: {each.status} {each.detail}")
            return self.report(results, "param load")
        results = self.fleet.param_list(target)
        for r in results.values():
            self.param_names.update(r.value or {})
        if action == "list":
            for r in results.values():
                for name, value in (r.value or {}).items():
                    if args.pattern.upper() in name.upper():
                        self.say(f"vehicle {r.sysid}: {name:<16} {value:g}")
            return self.report(results, "param list")
        if action == "save":
            fmt = args.format or ("qgc" if args.file.suffix.lower() == ".params" else "mavproxy")
            many = len(results) > 1
            for sysid, r in results.items():
                if r.ok:
                    path = per_vehicle_path(args.file, sysid, many)
                    comp = self.fleet.state(sysid).compid
                    save_params(ParamFile(dict(r.value), fmt, sysid, comp), path)
                    self.say(f"vehicle {sysid}: {len(r.value)} parameters -> {path}")
            return self.report(results, "param save")
        # diff
        reference = load_params(args.file).values
        status = self.report(results, "param fetch")
        for r in results.values():
            if not r.ok:
                continue
            rows = diff_params(reference, r.value)
            if not rows:
                self.say(f"vehicle {r.sysid}: same as {args.file}")
            for name, want, have in rows:
                w = "-" if want is None else f"{want:g}"
                h = "-" if have is None else f"{have:g}"
                self.say(f"vehicle {r.sysid}: {name:<16} file {w:>12}  vehicle {h:>12}")
            status |= 1 if rows else 0
        return status

    # ---- inspection and waiting ----------------------------------------------------------------
    def cmd_watch(self, args: argparse.Namespace, target: str) -> int:
        ids = None if target.strip().lower() == "all" else set(self.fleet.resolve_targets(target))
        types = args.types or None
        start = time.monotonic()
        n = 0
        with self.fleet.subscribe(None, types) as sub, contextlib.suppress(KeyboardInterrupt):
            while args.count is None or n < args.count:
                elapsed_s = time.monotonic() - start
                left = None if args.duration is None else args.duration - elapsed_s
                if left is not None and left <= 0:
                    break
                msg = sub.get(0.2 if left is None else min(left, 0.2))
                if msg is None or (ids is not None and msg.get_srcSystem() not in ids):
                    continue
                self.say(f"[{msg.get_srcSystem()}:{msg.get_srcComponent()}] {msg}")
                n += 1
        return 0 if n or args.count is None else 1

    def cmd_wait(self, args: argparse.Namespace, target: str) -> int:
        words = args.condition
        if words[0].lower() == "vehicles":
            if len(words) != 2 or not words[1].isdigit():
                raise ValueError("wait vehicles N")
            want = int(words[1])
            heard = self.fleet.wait_for_vehicles(want, args.wait_timeout_s)
            ok = len(heard) >= want
            self.say(f"wait vehicles {want}: {'REACHED' if ok else 'TIMEOUT'} heard {heard}")
            return 0 if ok else 1
        predicate, description = parse_condition(words)
        results = self.fleet.wait_until(target, predicate, args.wait_timeout_s, description)
        return self.report(results, "wait")
