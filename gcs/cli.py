"""`ultraswarm gcs`: one-shot commands for scripts and an interactive shell.

    ultraswarm gcs --connect udpin:0.0.0.0:14550 --target all mission upload m.plan
    ultraswarm gcs -t 1,2 arm && ultraswarm gcs -t 1,2 wait armed --timeout 5
    ultraswarm gcs convert flight.tlog flight.rrd
    ultraswarm gcs                      # interactive shell

Every command names its targets (--target: an id, a list 1,2,3, a group from --group NAME=1,2,
or all) and prints one line per vehicle: its ACK, or TIMEOUT. Exit status: 0 when every targeted
vehicle succeeded, 1 when any did not, 2 for usage errors.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from gcs.command_parser import HelpExit, Parser, UsageError, add_commands
from gcs.identity import GCS_COMPONENT_ID, GCS_SYSTEM_ID

DEFAULT_CONNECTION = "udpin:0.0.0.0:14550"


def _group_arg(text: str) -> tuple[str, list[int]]:
    name, sep, ids = text.partition("=")
    if not sep or not name.strip() or name.strip().isdigit():
        raise argparse.ArgumentTypeError(f"group {text!r}: use NAME=1,2,3")
    try:
        members = [int(i) for i in ids.split(",") if i.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"group {text!r}: {exc}") from exc
    if not members:
        raise argparse.ArgumentTypeError(f"group {text!r} has no members")
    return name.strip(), members


def build_parser() -> argparse.ArgumentParser:
    """The `ultraswarm gcs` command line."""
    parser = Parser(
        prog="ultraswarm gcs",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "-c",
        "--connect",
        action="append",
        default=None,
        metavar="SPEC",
        help=f"MAVLink connection (repeatable); default {DEFAULT_CONNECTION}",
    )
    parser.add_argument(
        "-t", "--target", default="all", help="all | ID | ID,ID,... | GROUP (default all)"
    )
    parser.add_argument(
        "-g",
        "--group",
        action="append",
        type=_group_arg,
        default=[],
        metavar="NAME=IDS",
        help="define a group, e.g. left=1,2,3",
    )
    parser.add_argument(
        "--vehicles",
        type=int,
        default=1,
        help="with --target all: wait for this many vehicles (default 1)",
    )
    parser.add_argument(
        "--discover-timeout",
        type=float,
        default=3.0,
        help="seconds to wait for the targets to be heard",
    )
    parser.add_argument("--timeout", type=float, default=1.0, help="per-attempt timeout, s")
    parser.add_argument("--retries", type=int, default=3, help="resends after a timeout")
    parser.add_argument("--sysid", type=int, default=GCS_SYSTEM_ID, help="our system id")
    parser.add_argument(
        "--signing-key",
        metavar="PASSPHRASE",
        default=None,
        help="sign everything sent (MAVLink 2); the key is SHA-256 of the passphrase, as "
        "MAVProxy's `signing setup PASSPHRASE` makes it",
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        default=Path("logs"),
        help="session tlog and .rrd go here (default ./logs)",
    )
    parser.add_argument("--no-log", action="store_true", help="write no session logs")
    parser.add_argument("--no-rerun", action="store_true", help="tlog only, no .rrd")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    add_commands(sub)
    sub.add_parser("shell", help="interactive shell (the default without a command)")
    p = sub.add_parser("convert", help="replay a tlog into a rerun .rrd")
    p.add_argument("tlog", type=Path)
    p.add_argument("rrd", type=Path)
    return parser


def _session_paths(log_dir: Path, wall: datetime.datetime) -> tuple[Path, Path]:
    stem = wall.strftime("gcs-%Y%m%d-%H%M%S")
    return log_dir / f"{stem}.tlog", log_dir / f"{stem}.rrd"


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Run `ultraswarm gcs` with argv (without the program name); the exit status."""
    out = out or sys.stdout
    parser = build_parser()
    try:
        args = parser.parse_args(list(argv) if argv is not None else None)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    except HelpExit as exc:
        return exc.status
    if args.command == "convert":
        return _convert(args, out)

    from gcs.commands import GcsSession
    from gcs.fleet import Fleet
    from gcs.links import LinkError
    from gcs.signing import key_from_passphrase
    from gcs.telemetry_log import SessionRecorder

    try:
        key = None if args.signing_key is None else key_from_passphrase(args.signing_key)
    except ValueError as exc:
        print(f"ultraswarm gcs: {exc}", file=sys.stderr)
        return 2
    recorder = None
    if not args.no_log:
        tlog_path, rrd_path = _session_paths(args.log_dir, datetime.datetime.now())
        recorder = SessionRecorder(
            tlog_path, None if args.no_rerun else rrd_path, gcs_sysid=args.sysid
        )
    try:
        fleet = Fleet(
            args.connect or [DEFAULT_CONNECTION],
            sysid=args.sysid,
            compid=GCS_COMPONENT_ID,
            groups=dict(args.group),
            recorder=recorder,
            timeout_s=args.timeout,
            retries=args.retries,
            signing_key=key,
        )
    except (LinkError, ValueError) as exc:
        print(f"ultraswarm gcs: {exc}", file=sys.stderr)
        if recorder is not None:
            recorder.close()
        return 2
    session = GcsSession(fleet, out=out, default_target=args.target)
    try:
        fleet.start()
        if args.command in (None, "shell"):
            from gcs.shell import GcsShell

            GcsShell(session).cmdloop()
            return 0
        session.await_targets(args.target, args.vehicles, args.discover_timeout)
        return session.run(args)
    except KeyboardInterrupt:
        return 130
    finally:
        fleet.close()
        if recorder is not None:
            recorder.close()
            where = ", ".join(str(p) for p in (recorder.tlog_path, recorder.rrd_path) if p)
            drops = f" ({recorder.dropped} dropped)" if recorder.dropped else ""
            print(f"session log: {where}{drops}", file=sys.stderr)


def _convert(args: argparse.Namespace, out: TextIO) -> int:
    from gcs.convert import convert_tlog

    try:
        n = convert_tlog(args.tlog, args.rrd)
    except (FileNotFoundError, ValueError) as exc:
        print(f"ultraswarm gcs convert: {exc}", file=sys.stderr)
        return 1
    print(f"{args.tlog} -> {args.rrd}: {n} messages", file=out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
