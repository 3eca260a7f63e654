"""`ultraswarm design <step>`: the automated design method, one command per step and one for the
chain.

    ultraswarm design collect --airframe coax --variant 1 --seed 0 --out runs/c
    ultraswarm design fit runs/c/logs/*.usflog [--heldout LOG...] --out model.json [--plots DIR]
    ultraswarm design evolve --model model.json --task waypoint --seed 0 --out runs/e
    ultraswarm design evaluate --controller controller.json --task waypoint --out runs/v
    ultraswarm design run --airframe coax --task waypoint --seed 0 --out runs/d [--ray auto]
    ultraswarm design tailor --variants 1-5 --task velocity --seed 0 --out runs/t
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from design.flightdata import FlightDataError

AIRFRAMES = ("coax", "xcell")


def _common_evolve(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", choices=("waypoint", "velocity"), default="waypoint")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--generations", type=int, default=None, help="task generations (after bootstrap)"
    )
    p.add_argument("--bootstrap", type=int, default=None, help="yaw-bootstrap generations")
    p.add_argument("--instances", type=int, default=4, help="task instances per generation")
    p.add_argument("--method", choices=("es", "cma", "both"), default="es")
    p.add_argument(
        "--start-speed", type=float, default=0.0, metavar="MPS",
        help="robustness: random start velocity per axis on the learned model (m/s)",
    )  # fmt: skip
    p.add_argument(
        "--model-spread", type=float, default=0.0, metavar="FRACTION",
        help="robustness: relative spread of the model's coefficients per task instance",
    )  # fmt: skip
    p.add_argument(
        "--ray", default=None, metavar="ADDR", help="evaluate on Ray: 'auto', 'local' or an address"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ultraswarm design", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="step", required=True)

    c = sub.add_parser("collect", help="fly an excitation flight on a SITL helicopter")
    c.add_argument("--airframe", choices=AIRFRAMES, default="coax")
    c.add_argument(
        "--variant", type=int, default=1, help="variant seed: which individual helicopter"
    )
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", type=Path, required=True)

    f = sub.add_parser("fit", help="identify the acceleration model from flight logs")
    f.add_argument("logs", nargs="+", type=Path)
    f.add_argument("--heldout", nargs="*", type=Path, default=[])
    f.add_argument("--airframe", choices=AIRFRAMES, default="coax")
    f.add_argument("--variant", type=int, default=None)
    f.add_argument("--out", type=Path, required=True)
    f.add_argument("--plots", type=Path, default=None)
    f.add_argument("--no-refine", action="store_true", help="least squares only")

    e = sub.add_parser("evolve", help="evolve the modular network on the learned model")
    e.add_argument("--model", type=Path, required=True)
    e.add_argument("--out", type=Path, required=True)
    e.add_argument("--resume", action="store_true", help="go on from DIR's checkpoint")
    _common_evolve(e)

    v = sub.add_parser("evaluate", help="fly a controller file (and the PID) on JSBSim")
    v.add_argument("--controller", type=Path, required=True)
    v.add_argument("--task", choices=("waypoint", "velocity"), default="waypoint")
    v.add_argument("--variant", type=int, default=1)
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--instances", type=int, default=2)
    v.add_argument(
        "--model", type=Path, default=None,
        help="also score this model's open-loop error on the flights flown",
    )  # fmt: skip
    v.add_argument("--out", type=Path, required=True)
    v.add_argument("--ray", default=None, metavar="ADDR")

    r = sub.add_parser("run", help="collect -> fit -> evolve -> evaluate, all in DIR")
    r.add_argument("--airframe", choices=AIRFRAMES, default="coax")
    r.add_argument("--variant", type=int, default=1)
    r.add_argument("--eval-instances", type=int, default=2)
    r.add_argument("--out", type=Path, required=True)
    _common_evolve(r)

    t = sub.add_parser(
        "tailor", help="design per coax variant, fly every controller on every variant (table)"
    )
    t.add_argument("--variants", default="1-5", help="variant seeds: 1-5 or 1,3,7")
    t.add_argument("--eval-instances", type=int, default=4, help="JSBSim instances per cell")
    t.add_argument("--out", type=Path, required=True, help="run directory (resumed if it exists)")
    _common_evolve(t)
    t.set_defaults(
        task="velocity", method="cma", generations=100, bootstrap=15, start_speed=0.5,
        model_spread=0.2,
    )  # fmt: skip
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.step == "collect":
            from design.collect import CollectConfig, collect

            res = collect(
                args.out, CollectConfig(args.airframe, args.variant, args.seed), progress=True
            )
            print(json.dumps(res.to_json(), indent=1))
            return 0 if res.ok else 1
        if args.step == "fit":
            from design.fit import fit_logs, write_fit

            result = fit_logs(
                args.logs, args.heldout, args.airframe, args.variant, refine=not args.no_refine
            )
            write_fit(result, args.out, args.plots)
            print(result.table())
            print(f"model: {args.out}")
            return 0
        from design import pipeline

        if args.step == "evolve":
            pipeline.evolve_cli(args)
            return 0
        if args.step == "evaluate":
            pipeline.evaluate_cli(args)
            return 0
        if args.step == "run":
            pipeline.run_cli(args)
            return 0
        if args.step == "tailor":
            from design.tailor import tailor_cli

            tailor_cli(args)
            return 0
    except (FlightDataError, ValueError, FileNotFoundError) as exc:
        print(f"ultraswarm design {args.step}: {exc}", file=sys.stderr)
        return 2
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
