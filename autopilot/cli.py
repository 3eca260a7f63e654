"""`python -m autopilot.cli` / `ultraswarm autopilot`: run one autopilot process.

    python -m autopilot.cli --sysid 1 --hal udp:127.0.0.1:4561 --mavlink-port 18571 \\
        --gcs 127.0.0.1:14550 --params vehicle1.params --origin 47.3977,8.5456,488
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from autopilot.vehicle import DEFAULT_ORIGIN
from flightcore.geodesy import GeodeticOrigin

DEFAULT_GCS = ("127.0.0.1:14550", "127.0.0.1:14540")
HAL_PORT_BASE = 4560
MAVLINK_PORT_BASE = 18570


def _host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: expected HOST:PORT")
    return host, int(port)


def _origin(text: str) -> GeodeticOrigin:
    try:
        return GeodeticOrigin.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _sysid(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 250:
        raise argparse.ArgumentTypeError(f"sysid {text!r} must be 1..250")
    return int(text)


def _param(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ultraswarm autopilot",
        description="Run one UltraSwarm autopilot: HAL link to the simulator or MCU board, "
        "MAVLink to ground stations.",
    )
    p.add_argument("--sysid", type=_sysid, required=True, help="MAVLink system id, 1..250")
    p.add_argument(
        "--hal",
        help="udp:HOST:PORT (SITL lockstep; bind there) or "
        f"serial:/dev/X[:baud] (default udp:127.0.0.1:{HAL_PORT_BASE}+sysid)",
    )
    p.add_argument(
        "--mavlink-port",
        type=int,
        help=f"local UDP port for MAVLink (default {MAVLINK_PORT_BASE}+sysid)",
    )
    p.add_argument("--mavlink-host", default="0.0.0.0", help="address to bind MAVLink on")
    p.add_argument(
        "--gcs",
        type=_host_port,
        action="append",
        help=f"HOST:PORT to send all MAVLink to; repeatable (default {' and '.join(DEFAULT_GCS)})",
    )
    p.add_argument("--params", type=Path, help="parameter file: loaded, rewritten on change")
    p.add_argument(
        "--param",
        type=_param,
        action="append",
        metavar="NAME=VALUE",
        help="set a parameter at start, after the file (repeatable; e.g. CA_AIRFRAME=1)",
    )
    p.add_argument("--log-dir", type=Path, help="directory for the flight logs")
    p.add_argument(
        "--origin",
        type=_origin,
        default=DEFAULT_ORIGIN,
        help="geodetic origin of the arena NED frame: LAT,LON,ALT (deg, deg, m)",
    )
    p.add_argument(
        "--trusted",
        action="append",
        metavar="HOST",
        help="hosts allowed to set MAVLink signing keys (default 127.0.0.1)",
    )
    p.add_argument(
        "--hal-silence-s",
        type=float,
        default=5.0,
        help="warn when no HAL frame came for this long (wall clock)",
    )
    p.add_argument(
        "--controller",
        type=Path,
        metavar="FILE",
        help="fly an evolved controller file (controller.json) where it applies; a file of "
        "another layout or of another airframe than CA_AIRFRAME's is refused and the baseline "
        "flies",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from autopilot.runtime import Runtime, RuntimeConfig, reexec

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format=f"%(asctime)s autopilot{args.sysid} %(levelname)s %(message)s",
    )
    config = RuntimeConfig(
        sysid=args.sysid,
        hal=args.hal or f"udp:127.0.0.1:{HAL_PORT_BASE + args.sysid}",
        mavlink_host=args.mavlink_host,
        mavlink_port=args.mavlink_port,
        gcs=tuple(args.gcs) if args.gcs else tuple(_host_port(g) for g in DEFAULT_GCS),
        params_path=args.params,
        log_dir=args.log_dir,
        origin=args.origin,
        trusted_hosts=frozenset(args.trusted or ["127.0.0.1"]),
        hal_silence_s=args.hal_silence_s,
        params=tuple(args.param or ()),
        controller_path=args.controller,
    )
    try:
        runtime = Runtime(config)
    except (OSError, ValueError) as exc:
        logging.getLogger("autopilot").error("cannot start: %s", exc)
        return 2
    code = runtime.run()
    if runtime.vehicle.reboot_requested == 1:
        reexec(argv)
    return code


if __name__ == "__main__":
    sys.exit(main())
