"""The command grammar the one-shot CLI (gcs/cli.py) and the interactive shell (gcs/shell.py)
share: every fleet command's arguments, and an argparse parser that raises instead of exiting."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gcs.modes import MODE_NAMES


class UsageError(Exception):
    """A command line that does not parse (raised instead of argparse's sys.exit)."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")

    def exit(self, status: int = 0, message: str | None = None) -> None:  # type: ignore[override]
        if message:
            sys.stderr.write(message)
        raise HelpExit(status)


class HelpExit(Exception):
    def __init__(self, status: int) -> None:
        super().__init__(status)
        self.status = status


def add_commands(sub: argparse._SubParsersAction) -> None:
    """The commands shared by the one-shot CLI and the shell."""
    p = sub.add_parser("status", help="table of mode, armed, position, battery, health, link")
    p.add_argument("--watch", action="store_true", help="refresh until Ctrl-C (or --count)")
    p.add_argument("--period", type=float, default=1.0, help="refresh period, s")
    p.add_argument("--count", type=int, default=None, help="number of refreshes with --watch")

    for name, text in (("arm", "arm the motors"), ("disarm", "disarm the motors")):
        p = sub.add_parser(name, help=text)
        p.add_argument("--force", action="store_true", help="param2 = 21196: skip checks")

    p = sub.add_parser("mode", help="set flight mode by name")
    p.add_argument(
        "name",
        type=str.upper,
        choices=MODE_NAMES,
        metavar="NAME",
        help=f"one of {', '.join(MODE_NAMES)}",
    )

    p = sub.add_parser("takeoff", help="take off to an altitude above home")
    p.add_argument("alt_m", type=float, help="metres above home")
    sub.add_parser("land", help="land where you are")
    sub.add_parser("return", help="return to launch and land")

    p = sub.add_parser("goto", help="fly to an arena NED point (DO_REPOSITION)")
    p.add_argument("north_m", type=float)
    p.add_argument("east_m", type=float)
    p.add_argument("down_m", type=float, help="negative is up: -1.5 is 1.5 m above the floor")
    p.add_argument("--yaw-deg", type=float, default=None)

    p = sub.add_parser("velocity", help="stream a velocity setpoint at >= 10 Hz ('velocity stop')")
    p.add_argument("values", nargs="+", help="VN VE VD in m/s (body: forward right down), or stop")
    p.add_argument("--frame", choices=("ned", "body"), default="ned")
    p.add_argument("--yaw-rate-degps", type=float, default=None)
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="seconds to stream (one-shot default 5; shell default: until stopped)",
    )
    p.add_argument(
        "--mode",
        type=str.upper,
        choices=MODE_NAMES,
        default=None,
        help="switch to this mode once the stream runs (e.g. OFFBOARD)",
    )

    p = sub.add_parser("mission", help="mission upload/download/start/clear")
    msub = p.add_subparsers(dest="action", required=True, parser_class=Parser)
    m = msub.add_parser("upload", help="upload a .plan or .waypoints file")
    m.add_argument("file", type=Path)
    m = msub.add_parser("download", help="download into a .plan or .waypoints file")
    m.add_argument("file", type=Path, help="with several vehicles: NAME-<id>.ext per vehicle")
    msub.add_parser("start", help="MISSION_START")
    msub.add_parser("clear", help="MISSION_CLEAR_ALL")

    p = sub.add_parser("param", help="param list/get/set/load/save/diff")
    psub = p.add_subparsers(dest="action", required=True, parser_class=Parser)
    q = psub.add_parser("list", help="fetch and print all parameters")
    q.add_argument("pattern", nargs="?", default="", help="only names containing this")
    q = psub.add_parser("get", help="read one parameter")
    q.add_argument("name")
    q = psub.add_parser("set", help="set one parameter")
    q.add_argument("name")
    q.add_argument("value", type=float)
    q = psub.add_parser("load", help="set every parameter of a MAVProxy or QGC file")
    q.add_argument("file", type=Path)
    q = psub.add_parser("save", help="save all parameters (.params: QGC format, else MAVProxy)")
    q.add_argument("file", type=Path)
    q.add_argument("--format", choices=("mavproxy", "qgc"), default=None)
    q = psub.add_parser("diff", help="compare the vehicle's parameters with a file")
    q.add_argument("file", type=Path)

    p = sub.add_parser("manual", help="fly with the keyboard (MANUAL_CONTROL at the stream rate)")
    p.add_argument(
        "--mode",
        type=str.upper,
        choices=MODE_NAMES,
        default=None,
        help="switch to this mode first (e.g. STABILIZED)",
    )

    p = sub.add_parser("signing", help="set (setup) or clear (remove) the vehicles' signing key")
    p.add_argument(
        "action",
        choices=("setup", "remove"),
        help="setup: send our --signing-key (trusted link, disarmed); remove: signing off",
    )

    p = sub.add_parser("watch", help="print raw messages as they arrive")
    p.add_argument("types", nargs="*", type=str.upper, help="message names (default: all)")
    p.add_argument("--count", type=int, default=None, help="stop after this many")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")

    p = sub.add_parser("wait", help="wait for a condition on every target")
    p.add_argument(
        "condition",
        nargs="+",
        help="vehicles N | armed | disarmed | landed | in-air | mission-complete | "
        "heartbeat | mode NAME | altitude ALT_M | position N E D [R]",
    )
    p.add_argument("--timeout", dest="wait_timeout_s", type=float, default=30.0, help="seconds")
