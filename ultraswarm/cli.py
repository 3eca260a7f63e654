"""`ultraswarm <subcommand>`: dispatch to each part's own CLI.

Each part keeps its CLI beside its code (autopilot/cli.py, sitl/cli.py, gcs/cli.py, ...) with
`build_parser()` and `main(argv) -> int`; this module only routes, and imports a part when it is
used, so the onboard autopilot runs without the simulator's or the ground station's packages.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module with main(argv), one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "sitl": ("sitl.cli", "run the SITL world: N JSBSim helicopters with their autopilots"),
    "autopilot": ("autopilot.cli", "run one helicopter's autopilot (on the vehicle or in SITL)"),
    "gcs": ("gcs.cli", "the ground station: fly one helicopter or a flock, log to tlog and rerun"),
    "regress": ("ultraswarm.regress", "run SITL regression scenarios and write reports"),
    "relay": ("sitl.mocap.service", "the tracking relay: a mocap system or feed to every vehicle"),
    "demo": ("ultraswarm.demo", "the demo: three helicopters fly missions through the GCS, logged"),
    "design": (
        "design.cli",
        "the automated design method: identify, evolve and evaluate controllers",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ultraswarm",
        description="Autopilot, ground station and JSBSim simulator for flocks of miniature "
        "coaxial helicopters.",
        epilog="Run `ultraswarm <subcommand> --help` for each subcommand's options.",
    )
    sub = parser.add_subparsers(dest="subcommand", metavar="<subcommand>")
    for name, (_module, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        parser.error(f"unknown subcommand {name!r}; choose from {', '.join(SUBCOMMANDS)}")
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
