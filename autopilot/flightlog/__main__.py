"""`python -m autopilot.flightlog FILE...`: a summary of each flight log (records per type,
duration, dropped records, events)."""

from __future__ import annotations

import argparse
import sys

from autopilot.flightlog.reader import FlightLogError, read_flight_log


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m autopilot.flightlog", description=__doc__)
    parser.add_argument("paths", nargs="+", help="flight log files (.usflog)")
    parser.add_argument("--events", action="store_true", help="list every event")
    args = parser.parse_args(argv)
    status = 0
    for path in args.paths:
        try:
            log = read_flight_log(path)
        except (OSError, FlightLogError) as exc:
            print(f"{path}: {exc}", file=sys.stderr)
            status = 1
            continue
        times = [int(r["t_us"][i]) for r in log.records.values() if len(r) for i in (0, -1)]
        span_s = (max(times) - min(times)) * 1e-6 if times else 0.0
        print(f"{path}: {span_s:.2f} s, {log.dropped} dropped, meta {log.meta}")
        for name, rec in log.records.items():
            print(f"  {name:10s} {len(rec):8d}")
        if log.truncated_bytes:
            print(f"  (cut short: {log.truncated_bytes} bytes of a last record)")
        if args.events:
            for t_us, severity, text in log.events():
                print(f"  {t_us * 1e-6:10.3f} s  [{severity}] {text}")
    return status


if __name__ == "__main__":
    sys.exit(main())
