"""The steps behind `ultraswarm design evolve | evaluate | run`: files in, files out, plots and
reports. The pieces they chain live in their own modules (collect, fit, evolve, evaluate)."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.control.neural import (
    ControllerFile,
    NetworkLayout,
    NeuralNetwork,
    parse_controller_file,
)
from design.backend import make_backend
from design.evolve import Evolution, EvolutionConfig, EvolutionState, load_checkpoint, plot_fitness
from design.fit import FitResult, fit_logs, load_model, write_fit
from design.learned_sim import evaluate_on_model
from design.model import AccelModel
from design.tasks import COAX_VELOCITY_SCALE, TaskConfig, eq2_of, make_instances

DEFAULT_GENERATIONS = 150
DEFAULT_BOOTSTRAP = 20
EVAL_SEED_OFFSET = 424_242  # JSBSim evaluation instances are never ones evolution saw


def task_config(
    task: str, airframe: str, start_speed_mps: float = 0.0, model_spread: float = 0.0
) -> TaskConfig:
    """The task as the airframe flies it: the velocity task scaled to the coax's envelope;
    the robustness draws for evolution on the learned model."""
    scale = COAX_VELOCITY_SCALE if (task == "velocity" and airframe == "coax") else 1.0
    return TaskConfig(
        task, speed_scale=scale, start_speed_mps=start_speed_mps, model_spread=model_spread
    )


def evolve(
    model: AccelModel,
    cfg: EvolutionConfig,
    out: Path,
    ray: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> EvolutionState:
    """One evolution run with checkpoints in out; returns its final state."""
    out.mkdir(parents=True, exist_ok=True)
    layout = NetworkLayout(cfg.task.task, cfg.hidden)
    backend = make_backend(ray)
    ckpt = out / f"checkpoint_{cfg.method}.npz"
    state = load_checkpoint(ckpt, cfg) if resume and ckpt.exists() else None
    run = Evolution(cfg, backend.model_evaluator(model, layout), checkpoint=ckpt, state=state)
    return run.run(progress=progress)


def controller_file(
    model: AccelModel, cfg: EvolutionConfig, st: EvolutionState, extra: dict[str, Any]
) -> ControllerFile:
    layout = NetworkLayout(cfg.task.task, cfg.hidden)
    provenance = {
        "designed_by": "ultraswarm design evolve",
        "method": cfg.method,
        "evolution": cfg.to_json(),
        "final_best_fitness": st.best_fitness[-1] if st.best_fitness else None,
        "evaluations": st.evaluations[-1] if st.evaluations else 0,
        "model": {
            "airframe": model.airframe,
            "provenance": model.provenance,
            "lags_s": model.taus_s.tolist(),
        },
        "timestep_s": cfg.task.dt_s,
        **extra,
    }
    return ControllerFile(
        model.airframe,
        {cfg.task.task: NeuralNetwork(layout, np.array(st.population[0]))},
        provenance,
    )


def _evolution_config(args: argparse.Namespace, airframe: str, method: str) -> EvolutionConfig:
    return EvolutionConfig(
        task_config(args.task, airframe, args.start_speed, args.model_spread),
        method=method,
        generations=DEFAULT_GENERATIONS if args.generations is None else args.generations,
        bootstrap=DEFAULT_BOOTSTRAP if args.bootstrap is None else args.bootstrap,
        instances=args.instances,
        seed=args.seed,
    )


def evolve_step(
    model: AccelModel, args: argparse.Namespace, out: Path, resume: bool = False
) -> tuple[dict[str, EvolutionState], EvolutionConfig]:
    methods = ("es", "cma") if args.method == "both" else (args.method,)
    states: dict[str, EvolutionState] = {}
    cfg = _evolution_config(args, model.airframe, methods[0])
    for m in methods:
        cfg_m = _evolution_config(args, model.airframe, m)
        states[m] = evolve(model, cfg_m, out, ray=args.ray, resume=resume)
    plot_fitness(
        {("paper ES" if m == "es" else "CMA-ES"): st for m, st in states.items()},
        cfg.bootstrap,
        out / "fitness.png",
        f"{model.airframe}, {args.task} task on the learned model (seed {args.seed})",
    )
    # The deployed network: with one method its champion; with both, the champion that scores
    # better on validation instances neither run saw (on the learned model).
    validation = make_instances(cfg.task, args.seed + EVAL_SEED_OFFSET + 1, 8)
    layout = NetworkLayout(cfg.task.task, cfg.hidden)
    scores = {
        m: float(evaluate_on_model(model, layout, st.population[:1], validation)[0])
        for m, st in states.items()
    }
    chosen = max(scores, key=lambda m: scores[m])
    cf = controller_file(
        model,
        _evolution_config(args, model.airframe, chosen),
        states[chosen],
        {"validation_fitness_on_model": scores, "chosen": chosen},
    )
    (out / "controller.json").write_text(cf.dumps())
    (out / "evolve.json").write_text(
        json.dumps(
            {
                m: {
                    "config": _evolution_config(args, model.airframe, m).to_json(),
                    "best_fitness": st.best_fitness,
                    "mean_fitness": st.mean_fitness,
                    "evaluations": st.evaluations,
                    "validation_fitness_on_model": scores[m],
                }
                for m, st in states.items()
            }
            | {"deployed": chosen},
            indent=1,
        )
    )
    return states, cfg


def evolve_cli(args: argparse.Namespace) -> None:
    model = load_model(args.model)
    evolve_step(model, args, args.out, resume=args.resume)
    print(f"controller: {args.out / 'controller.json'}; fitness plot: {args.out / 'fitness.png'}")


# -- evaluation on JSBSim --------------------------------------------------------------------------


def evaluate_step(
    controller: ControllerFile,
    task: str,
    variant: int,
    seed: int,
    k: int,
    out: Path,
    ray: str | None,
    model: AccelModel | None = None,
) -> dict[str, Any]:
    """Both controllers on JSBSim; with the model, also its open-loop error on the flights
    each controller really flew (where the learned model and "reality" part)."""
    from design.evaluate import evaluate_on_jsbsim

    out.mkdir(parents=True, exist_ok=True)
    cfg = task_config(task, controller.airframe)
    instances = make_instances(cfg, seed + EVAL_SEED_OFFSET, k)
    backend = make_backend(ray)
    results = {}
    for name, ctl in (("pid", None), ("evolved", controller)):
        runs = evaluate_on_jsbsim(
            ctl, instances, controller.airframe, variant, seed, map_fn=backend.map,
            vehicle_log_root=out / "flights" / name,
        )  # fmt: skip
        results[name] = runs
    summary = {name: summarise_runs(task, runs) for name, runs in results.items()}
    if model is not None:
        for name in results:
            summary[name]["model_open_loop_error"] = model_error_on_flights(
                model, sorted((out / "flights" / name).glob("*/*.usflog"))
            )
    plot_evaluation(task, instances, results, out / f"jsbsim_{task}.png")
    (out / "evaluation.json").write_text(json.dumps(summary, indent=1))
    return summary


def model_error_on_flights(model: AccelModel, logs: list[Path]) -> dict[str, Any]:
    """The model's open-loop error per horizon on flight logs (as the fit's held-out score)."""
    from design.flightdata import FlightDataError, load_flight_log
    from design.identify import open_loop_errors, simulate_accel

    try:
        data = [load_flight_log(p) for p in logs]
        return open_loop_errors(lambda d, s, h: simulate_accel(model, d, s, h), data)
    except FlightDataError as exc:
        return {"error": str(exc)}


def summarise_runs(task: str, runs) -> dict[str, Any]:
    fit = [r.fitness for r in runs]
    out: dict[str, Any] = {
        "fitness_per_instance": fit,
        "fitness_mean": float(np.mean(fit)),
        "crashes": sum(r.crashed for r in runs),
        "lost": sum(r.lost for r in runs),
    }
    if task == "waypoint":
        out["eq1_mean_mps"] = out["fitness_mean"]
        out["waypoints_visited"] = [r.visited for r in runs]
        out["closest_approach_m"] = [r.closest_m for r in runs]
    else:
        out["eq2_mean_m2ps2"] = float(np.mean(eq2_of(np.array(fit))))
    return out


def plot_evaluation(task: str, instances, results: dict[str, list], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = len(instances)
    if task == "waypoint":
        fig, axes = plt.subplots(1, k, figsize=(5 * k, 5), squeeze=False)
        for i, ax in enumerate(axes[0]):
            wps = instances.waypoints[i]
            start = instances.start_ned_m[i]
            chain = np.vstack([start, wps])
            ax.plot(chain[:, 1], chain[:, 0], "k:", lw=0.8)
            for wp in wps:
                ax.add_patch(plt.Circle((wp[1], wp[0]), 0.305, fill=False, color="k"))
            for name, color in (("pid", "C3"), ("evolved", "C0")):
                p = results[name][i].trace_pos_ned_m
                if len(p):
                    ax.plot(
                        p[:, 1],
                        p[:, 0],
                        color=color,
                        label=f"{name} ({results[name][i].visited} visited)",
                    )
            ax.add_patch(plt.Circle((0, 0), 6.0, fill=False, color="grey", ls="--"))
            ax.set_aspect("equal")
            ax.set_xlabel("east (m)")
            ax.set_ylabel("north (m)")
            ax.set_title(f"instance {i}: waypoints with 1 ft (0.305 m) circles")
            ax.legend(fontsize=8)
    else:
        fig, axes = plt.subplots(3, k, figsize=(5 * k, 7), squeeze=False, sharex=True)
        for i in range(k):
            for a, label in enumerate(("v_north", "v_east", "v_down")):
                ax = axes[a, i]
                for name, color in (("pid", "C3"), ("evolved", "C0")):
                    r = results[name][i]
                    if len(r.trace_vel_ned_mps):
                        t = np.arange(len(r.trace_vel_ned_mps)) * instances.config.dt_s
                        ax.plot(t, r.trace_vel_ned_mps[:, a], color=color, lw=1, label=name)
                cmd = instances.commands[i][:, a]
                ax.plot(
                    np.arange(len(cmd)) * instances.config.dt_s, cmd, "k--", lw=1, label="commanded"
                )
                ax.set_ylabel(f"{label} (m/s)")
                ax.grid(alpha=0.3)
            axes[0, i].set_title(f"instance {i}")
            axes[-1, i].set_xlabel("time (s)")
        axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"JSBSim: evolved network against the PID ({task} task)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def evaluate_cli(args: argparse.Namespace) -> None:
    text = Path(args.controller).read_text()
    doc = json.loads(text)
    controller = parse_controller_file(text, str(doc.get("airframe")))
    model = load_model(args.model) if args.model is not None else None
    summary = evaluate_step(
        controller, args.task, args.variant, args.seed, args.instances, args.out, args.ray, model
    )
    print(json.dumps(summary, indent=1))


# -- the whole chain -------------------------------------------------------------------------------


def collect_step(
    out: Path, airframe: str, variant: int, seed: int, resume: bool = False
) -> dict[str, dict[str, Any]]:
    """The two excitation flights of one helicopter (its variant seed): training (seed) and
    held-out (seed + 1, a 25 s multisine only), under out/collect_train and out/collect_heldout.
    resume: a flight whose collect.json says it was flown with this config is kept; a cut one
    is flown again from scratch. ValueError when a flight failed (crash, no take-off, outside)."""
    import shutil

    from design.collect import CollectConfig, collect

    flights = {
        "train": CollectConfig(airframe, variant, seed),
        "heldout": CollectConfig(
            airframe, variant, seed + 1, axis_window_s=0.0, joint_window_s=25.0
        ),
    }
    results: dict[str, dict[str, Any]] = {}
    for name, cfg in flights.items():
        d = out / f"collect_{name}"
        done = d / "collect.json"
        if resume and done.exists():
            doc = json.loads(done.read_text())
            if doc["config"] == asdict(cfg):
                results[name] = doc["result"]
                continue
        if d.exists():
            shutil.rmtree(d)  # a cut or stale flight: its log would sit beside the new one
        results[name] = collect(d, cfg, progress=True).to_json()
    if not all(r["ok"] for r in results.values()):
        raise ValueError(f"collection flights failed: {results}")
    return results


def fit_step(
    collected: dict[str, dict[str, Any]], airframe: str, variant: int, seed: int, out: Path
) -> FitResult:
    """Identification from collect_step's flights: out/model.json and out/plots."""

    def logs(name: str) -> list[Path]:
        return [Path(p) for p in collected[name]["flight_logs"]]

    fit = fit_logs(logs("train"), logs("heldout"), airframe, variant, seed=seed)
    write_fit(fit, out / "model.json", out / "plots")
    return fit


def run_cli(args: argparse.Namespace) -> None:
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    collected = collect_step(out, args.airframe, args.variant, args.seed)
    timings["collect_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    fit = fit_step(collected, args.airframe, args.variant, args.seed, out)
    timings["fit_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    states, cfg = evolve_step(fit.model, args, out / "evolve")
    (out / "controller.json").write_text((out / "evolve" / "controller.json").read_text())
    timings["evolve_s"] = time.perf_counter() - t2
    t3 = time.perf_counter()
    controller = parse_controller_file((out / "controller.json").read_text(), args.airframe)
    evaluation = evaluate_step(
        controller,
        args.task,
        args.variant,
        args.seed,
        args.eval_instances,
        out / "evaluate",
        args.ray,
        fit.model,
    )
    timings["evaluate_s"] = time.perf_counter() - t3
    timings["total_s"] = time.perf_counter() - t0
    report = {
        "command": "ultraswarm design run "
        + " ".join(
            f"--{k.replace('_', '-')} {v}"
            for k, v in sorted(vars(args).items())
            if v is not None and k not in ("out", "step")
        )
        + f" --out {out}",
        "airframe": args.airframe,
        "variant_seed": args.variant,
        "task": args.task,
        "timestep_s": cfg.task.dt_s,
        "n_steps": cfg.task.n_steps,
        "collect": collected,
        "identification": fit.errors,
        "model": fit.model.to_json(),
        "evolution": {
            m: {"best_fitness_final": st.best_fitness[-1], "evaluations": st.evaluations[-1]}
            for m, st in states.items()
        },
        "evaluation_jsbsim": evaluation,
        "timings_s": timings,
    }
    (out / "report.json").write_text(json.dumps(report, indent=1, default=_jsonable))
    (out / "report.md").write_text(_report_md(report, fit.table()))
    print((out / "report.md").read_text())


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return asdict(x) if hasattr(x, "__dataclass_fields__") else str(x)


def _report_md(r: dict[str, Any], id_table: str) -> str:
    ev = r["evaluation_jsbsim"]
    dt, n = r["timestep_s"], r["n_steps"]
    lines = [
        f"# Design run: {r['airframe']} (variant {r['variant_seed']}), {r['task']} task",
        "",
        f"Reproduce: `{r['command']}`",
        "",
        f"Timestep {dt} s, N = {n} steps ({dt * n:g} s).",
        "",
        "## Identification (held-out flight, open loop)",
        "",
        id_table,
        "",
        "![identification error](plots/identification_error.png)",
        "![predictions](plots/identification_prediction.png)",
        "",
        "## Evolution on the learned model",
        "",
    ]
    for m, e in r["evolution"].items():
        best, n = e["best_fitness_final"], e["evaluations"]
        lines.append(f"- {m}: final generation best {best:.4f} after {n} evaluations")
    lines += [
        "",
        "![fitness](evolve/fitness.png)",
        "",
        "## On JSBSim (SITL truth), evolved against the PID",
        "",
    ]
    key = "eq1_mean_mps" if r["task"] == "waypoint" else "eq2_mean_m2ps2"
    for name in ("pid", "evolved"):
        s = ev[name]
        extra = f", waypoints visited {s['waypoints_visited']}" if r["task"] == "waypoint" else ""
        lines.append(
            f"- {name}: {key} = {s[key]:.4f}, crashes {s['crashes']}, lost {s['lost']}{extra}"
        )
        gap = s.get("model_open_loop_error", {}).get("1")
        if gap:
            lines.append(
                f"  - the model on these flights, open loop at 1 s: {gap['vel_mps']:.3f} m/s, "
                f"{gap['rate_radps']:.3f} rad/s"
            )
    lines += ["", f"![jsbsim](evaluate/jsbsim_{r['task']}.png)", "", "## Wall time", ""]
    for k, v in r["timings_s"].items():
        lines.append(f"- {k}: {v:.1f}")
    return "\n".join(lines) + "\n"


__all__ = [
    "collect_step",
    "evaluate_step",
    "evolve",
    "evolve_step",
    "fit_step",
    "run_cli",
    "summarise_runs",
    "task_config",
]
