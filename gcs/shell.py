"""The interactive GCS shell: the CLI's commands at a prompt, with readline history, completion
of commands, modes, targets and parameter names, and `help <command>`.

Shell-only commands: `target ID|LIST|GROUP|all` (the default target), `group NAME IDS`,
`vehicles`, `quit`. Any command also takes `-t TARGET` for itself.
"""

from __future__ import annotations

import argparse
import cmd
import contextlib
import shlex
from pathlib import Path

from gcs.command_parser import HelpExit, Parser, UsageError, add_commands
from gcs.commands import GcsSession
from gcs.conditions import CONDITION_NAMES
from gcs.modes import MODE_NAMES

HISTORY_FILE = Path.home() / ".ultraswarm_gcs_history"


def build_shell_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="gcs", add_help=False)
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    add_commands(sub)
    for p in sub.choices.values():
        p.add_argument(
            "-t",
            "--target",
            dest="target_override",
            default=None,
            metavar="TARGET",
            help="this command's target (default: the shell's)",
        )
    return parser


class GcsShell(cmd.Cmd):
    intro = "UltraSwarm GCS shell. 'help' lists commands, 'help <command>' explains one."

    def __init__(self, session: GcsSession, history_file: Path | None = HISTORY_FILE) -> None:
        super().__init__(stdout=session.out)
        self.session = session
        session.shell_mode = True
        self.parser = build_shell_parser()
        self._subparsers = next(
            a for a in self.parser._actions if isinstance(a, argparse._SubParsersAction)
        ).choices
        self.history_file = history_file
        self.last_status = 0
        self._load_history()

    @property
    def prompt(self) -> str:  # type: ignore[override]
        n = len(self.session.fleet.vehicles())
        return f"gcs [{self.session.target}] ({n} heard)> "

    def cmdloop(self, intro: str | None = None) -> None:
        """As cmd.Cmd's, but Ctrl-C at the prompt cancels the line instead of leaving (a running
        command is interrupted in `default`)."""
        while True:
            try:
                super().cmdloop(intro)
                return
            except KeyboardInterrupt:
                self.session.say("^C")
                intro = ""

    # ---- history -------------------------------------------------------------------------------
    def _load_history(self) -> None:
        try:
            import readline
        except ImportError:
            return
        if self.history_file is not None and self.history_file.exists():
            with contextlib.suppress(OSError):
                readline.read_history_file(str(self.history_file))

    def postloop(self) -> None:
        try:
            import readline
        except ImportError:
            return
        if self.history_file is not None:
            with contextlib.suppress(OSError):
                readline.set_history_length(2000)
                readline.write_history_file(str(self.history_file))

    # ---- running commands ----------------------------------------------------------------------
    def emptyline(self) -> bool:
        return False  # do not repeat the last command: that could re-arm a vehicle

    def default(self, line: str) -> bool:  # type: ignore[override]
        try:
            words = shlex.split(line)
        except ValueError as exc:
            self.session.say(f"error: {exc}")
            return False
        if not words:
            return False
        if words[0] not in self._subparsers:
            self.session.say(f"unknown command {words[0]!r}; 'help' lists commands")
            return False
        try:
            args = self.parser.parse_args(words)
        except UsageError as exc:
            self.session.say(str(exc))
            return False
        except HelpExit:
            return False
        try:
            self.last_status = self.session.run(args)
        except KeyboardInterrupt:
            self.session.say("interrupted")
        return False

    def do_help(self, arg: str) -> bool:
        """help [command]: list commands, or explain one."""
        name = arg.strip()
        if name in self._subparsers:
            self.session.say(self._subparsers[name].format_help())
        elif name:
            super().do_help(name)
        else:
            self.session.say("commands:")
            for n, p in self._subparsers.items():
                self.session.say(f"  {n:<10} {p.description or self._help_line(n)}")
            self.session.say("  target     set the default target: all | ID | ID,ID | GROUP")
            self.session.say("  group      define a group: group NAME 1,2,3")
            self.session.say("  vehicles   list the vehicles heard")
            self.session.say("  quit       leave (streams stop, logs are closed)")
        return False

    def _help_line(self, name: str) -> str:
        sub = next(a for a in self.parser._actions if isinstance(a, argparse._SubParsersAction))
        for action in sub._choices_actions:
            if action.dest == name:
                return action.help or ""
        return ""

    def do_target(self, arg: str) -> bool:
        """target ID|ID,ID|GROUP|all: the default target of the following commands."""
        text = arg.strip() or "all"
        try:
            ids = self.session.fleet.resolve_targets(text)
        except ValueError as exc:
            self.session.say(f"error: {exc}")
            return False
        self.session.target = text
        self.session.say(f"target {text}: {ids}")
        return False

    def do_group(self, arg: str) -> bool:
        """group NAME 1,2,3: define (or redefine) a named group of vehicles."""
        parts = arg.split()
        if len(parts) != 2 or parts[0].isdigit():
            self.session.say("usage: group NAME 1,2,3")
            return False
        try:
            members = [int(i) for i in parts[1].split(",") if i]
        except ValueError:
            self.session.say("usage: group NAME 1,2,3")
            return False
        self.session.fleet.groups[parts[0]] = members
        self.session.say(f"group {parts[0]} = {members}")
        return False

    def do_vehicles(self, arg: str) -> bool:
        """vehicles: the system ids heard so far."""
        self.session.say(str(self.session.fleet.vehicles()))
        return False

    def do_quit(self, arg: str) -> bool:
        """quit: leave the shell."""
        return True

    do_exit = do_quit
    do_EOF = do_quit

    # ---- completion ----------------------------------------------------------------------------
    def completenames(self, text: str, *ignored: object) -> list[str]:
        names = [*self._subparsers, "target", "group", "vehicles", "quit", "help"]
        return [n for n in names if n.startswith(text)]

    def completedefault(self, text: str, line: str, begidx: int, endidx: int) -> list[str]:
        words = line[:begidx].split()
        if not words:
            return []
        options = _completions(words, self.session)
        return [o for o in options if o.startswith(text) or o.lower().startswith(text.lower())]

    def complete_target(self, text: str, line: str, begidx: int, endidx: int) -> list[str]:
        options = ["all", *self.session.fleet.groups, *map(str, self.session.fleet.vehicles())]
        return [o for o in options if o.startswith(text)]


def _completions(words: list[str], session: GcsSession) -> list[str]:
    """Candidates for the next word after `words` (pure apart from reading fleet state)."""
    head = words[0]
    if head == "mode" or (head in ("velocity", "manual") and words[-1] == "--mode"):
        return list(MODE_NAMES)
    if head == "mission" and len(words) == 1:
        return ["upload", "download", "start", "clear"]
    if head == "param":
        if len(words) == 1:
            return ["list", "get", "set", "load", "save", "diff"]
        if words[1] in ("get", "set") and len(words) == 2:
            return sorted(session.param_names)  # learnt from the last param list
    if head == "wait" and len(words) == 1:
        return ["vehicles", *CONDITION_NAMES]
    if head == "wait" and words[-1] == "mode":
        return list(MODE_NAMES)
    if head == "watch":
        from dialect import mavlink

        return sorted(c.msgname for c in mavlink.mavlink_map.values())
    return []
