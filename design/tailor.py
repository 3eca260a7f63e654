"""Per-airframe tailoring (`ultraswarm design tailor`, issue 10 item 11; the paper's motivation:
no two toy helicopters are alike, so each is given a controller designed from its own data).

For each coax variant k (a sitl.variation seed: one individual helicopter) the design chain of
`design run` (design.pipeline's collect_step -> fit_step -> evolve_step, the same budget and seed
for every variant) designs a controller; then every controller, and the baseline PID, flies
every variant on JSBSim in-process (design.evaluate, the path of `design evaluate`) on the same
seeded task instances and world seed. The table: row = the variant a controller was designed
for, column = the variant it flies; per cell the task's score (eq. 1 or eq. 2) and crashes.
Tailoring pays where a column's diagonal (the helicopter's own controller) beats the mean of
the other designed controllers on that helicopter.

`--ray` fans the JSBSim flights of each cell out (one task instance per Ray task; the results
are the same); the design chain runs in this process.

Resumable: DIR/variant_k holds each design step's output (a finished step is kept, a cut one is
redone; evolution resumes from its checkpoint), DIR/cells/<row>_on_v<j>.json each finished cell.

    DIR/tailor.json          the run's configuration (a resume with another is refused)
    DIR/variant_k/           collect_train, collect_heldout, model.json, plots, evolve/
    DIR/cells/*.json         one cell: the runs' scores per instance
    DIR/report.{md,json}     the table; DIR/tailoring.png the heat map
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.control.neural import ControllerFile, parse_controller_file
from design.tasks import TASK_NAMES, TaskInstances, eq2_of, make_instances

AIRFRAME = "coax"  # the toy whose individuals differ; the XCell is one model
PID = "pid"  # the baseline row: the same PID on every variant


@dataclass(frozen=True)
class TailorConfig:
    variants: tuple[int, ...]
    task: str = "velocity"
    seed: int = 0
    method: str = "cma"
    generations: int = 100
    bootstrap: int = 15
    instances: int = 4  # per generation, on the learned model
    start_speed: float = 0.5
    model_spread: float = 0.2
    eval_instances: int = 4  # per cell, on JSBSim
    eval_steps: int | None = None  # None: the task's N (a test shortens it)

    def __post_init__(self) -> None:
        if len(self.variants) < 2 or len(set(self.variants)) != len(self.variants):
            raise ValueError(f"variants {self.variants}: need two or more distinct variant seeds")
        if self.task not in TASK_NAMES:
            raise ValueError(f"task {self.task!r}: expected one of {TASK_NAMES}")
        if self.eval_instances < 1:
            raise ValueError("eval_instances must be at least 1")

    def evolve_args(self) -> argparse.Namespace:
        """The arguments design.pipeline.evolve_step reads (as `design evolve` would get)."""
        return argparse.Namespace(
            task=self.task, seed=self.seed, method=self.method, generations=self.generations,
            bootstrap=self.bootstrap, instances=self.instances, start_speed=self.start_speed,
            model_spread=self.model_spread, ray=None,
        )  # fmt: skip


def parse_variants(text: str) -> tuple[int, ...]:
    """'1-5' or '1,3,7' (or both: '1-3,7') -> the variant seeds in order."""
    out: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            out += range(int(lo), int(hi) + 1) if hi else [int(lo)]
    except ValueError as exc:
        raise ValueError(f"--variants {text!r}: expected e.g. 1-5 or 1,3,7") from exc
    return tuple(out)


def row_name(designed_for: int | str) -> str:
    return PID if designed_for == PID else f"v{designed_for}"


# -- the table (pure) ------------------------------------------------------------------------------


def cell_score(task: str, fitness: Sequence[float]) -> dict[str, Any]:
    """A cell's score: the mean of eq. 1 (m/s) or eq. 2 (m^2/s^2) over the flights that ran
    their N steps; flights that did not (crash or cut) are counted, not averaged."""
    f = np.asarray(fitness, dtype=float)
    done = np.isfinite(f)
    score = f[done] if task == "waypoint" else eq2_of(f[done])
    return {
        "score": float(np.mean(score)) if done.any() else math.nan,
        "per_instance": [float(x) if np.isfinite(x) else None for x in
                         (f if task == "waypoint" else eq2_of(f))],
        "incomplete": int((~done).sum()),
    }  # fmt: skip


def better(task: str, a: float, b: float) -> bool:
    """a is better than b (eq. 1 is maximised, eq. 2 minimised)."""
    return a > b if task == "waypoint" else a < b


def tailoring_table(
    task: str, variants: Sequence[int], cells: dict[tuple[str, int], dict[str, Any]]
) -> dict[str, Any]:
    """The k x j table from the cells (row name, flown-on variant) -> {"fitness_per_instance",
    "crashes"}; per column the helicopter's own controller against the others' mean."""
    rows = [row_name(k) for k in variants] + ([PID] if any(r == PID for r, _ in cells) else [])
    table = {
        r: {j: cell_score(task, cells[(r, j)]["fitness_per_instance"])
            | {"crashes": int(cells[(r, j)]["crashes"])} for j in variants}
        for r in rows
    }  # fmt: skip
    columns = {}
    for j in variants:
        own = table[row_name(j)][j]["score"]
        others = [table[row_name(k)][j]["score"] for k in variants if k != j]
        others_mean = float(np.nanmean(others)) if not all(map(math.isnan, others)) else math.nan
        columns[j] = {
            "own": own,
            "others_mean": others_mean,
            "own_minus_others": own - others_mean,
            "own_better_than_others_mean": better(task, own, others_mean),
            "own_rank": 1 + sum(better(task, o, own) for o in others if not math.isnan(o)),
            "pid": table[PID][j]["score"] if PID in table else None,
        }
    diag = [columns[j]["own"] for j in variants]
    off = [table[row_name(k)][j]["score"] for j in variants for k in variants if k != j]
    # Own against others mixes in how good each design is overall (row) and how hard each
    # helicopter is (column); the double-centred table keeps only the interaction, whose
    # diagonal is what tailoring adds (0 when every controller flies every helicopter alike).
    m = np.array([[table[row_name(k)][j]["score"] for j in variants] for k in variants])
    resid = m - np.nanmean(m, 1, keepdims=True) - np.nanmean(m, 0, keepdims=True) + np.nanmean(m)
    off_mask = ~np.eye(len(variants), dtype=bool)
    crashes_diag = sum(table[row_name(j)][j]["crashes"] for j in variants)
    crashes_all = sum(table[row_name(k)][j]["crashes"] for j in variants for k in variants)
    return {
        "task": task,
        "metric": "eq1_mps" if task == "waypoint" else "eq2_m2ps2",
        "higher_is_better": task == "waypoint",
        "variants": list(variants),
        "table": {r: {str(j): c for j, c in row.items()} for r, row in table.items()},
        "columns": {str(j): c for j, c in columns.items()},
        "diagonal_mean": float(np.nanmean(diag)),
        "interaction_diagonal": [float(x) for x in np.diag(resid)],
        "interaction_diagonal_mean": float(np.nanmean(np.diag(resid))),
        "interaction_off_diagonal_rms": float(np.sqrt(np.nanmean(resid[off_mask] ** 2))),
        "off_diagonal_mean": float(np.nanmean(off)),
        "columns_own_better": sum(c["own_better_than_others_mean"] for c in columns.values()),
        "columns_own_best": sum(c["own_rank"] == 1 for c in columns.values()),
        "crashes_diagonal": crashes_diag,
        "crashes_off_diagonal": crashes_all - crashes_diag,
    }


# -- the run (shell) -------------------------------------------------------------------------------


def design_variant(cfg: TailorConfig, k: int, out: Path) -> ControllerFile:
    """Variant k's controller by the chain of `design run`, each finished step kept."""
    from design.fit import load_model
    from design.pipeline import collect_step, evolve_step, fit_step

    collected = collect_step(out, AIRFRAME, k, cfg.seed, resume=True)
    if not (out / "model.json").exists():
        fit_step(collected, AIRFRAME, k, cfg.seed, out)
    evolve_step(load_model(out / "model.json"), cfg.evolve_args(), out / "evolve", resume=True)
    return parse_controller_file((out / "evolve" / "controller.json").read_text(), AIRFRAME)


def eval_instances(cfg: TailorConfig) -> TaskInstances:
    """The JSBSim instances every cell flies (those of `design evaluate --seed S`)."""
    from dataclasses import replace

    from design.pipeline import EVAL_SEED_OFFSET, task_config

    task = task_config(cfg.task, AIRFRAME)
    if cfg.eval_steps is not None:
        task = replace(task, n_steps=cfg.eval_steps)
    return make_instances(task, cfg.seed + EVAL_SEED_OFFSET, cfg.eval_instances)


FlyCell = Callable[[ControllerFile | None, TaskInstances, int], dict[str, Any]]


def fly_cell(controller: ControllerFile | None, instances: TaskInstances, variant: int,
             seed: int, map_fn: Callable[..., Any] = map) -> dict[str, Any]:  # fmt: skip
    """One cell on JSBSim in-process: the controller (None: the PID) on variant's helicopter."""
    from design.evaluate import evaluate_on_jsbsim
    from design.pipeline import summarise_runs

    runs = evaluate_on_jsbsim(controller, instances, AIRFRAME, variant, seed, map_fn=map_fn)
    return summarise_runs(instances.config.task, runs)


def run_tailor(
    cfg: TailorConfig,
    out: Path,
    design: Callable[[TailorConfig, int, Path], ControllerFile] = design_variant,
    fly: FlyCell | None = None,
    ray: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Design per variant, fly every cell, write the report; what is on disk is kept."""
    from tqdm import tqdm

    from design.backend import make_backend

    out.mkdir(parents=True, exist_ok=True)
    stamp = out / "tailor.json"
    config = asdict(cfg) | {"variants": list(cfg.variants)}
    if stamp.exists() and json.loads(stamp.read_text()) != config:
        raise ValueError(f"{out} holds another tailoring run ({stamp}); use another --out")
    stamp.write_text(json.dumps(config, indent=1))
    if fly is None:
        backend = make_backend(ray)

        def fly(c: ControllerFile | None, inst: TaskInstances, j: int) -> dict[str, Any]:
            return fly_cell(c, inst, j, cfg.seed, backend.map)

    controllers: dict[str, ControllerFile | None] = {PID: None}
    for k in tqdm(cfg.variants, desc="design per variant", disable=not progress):
        controllers[row_name(k)] = design(cfg, k, out / f"variant_{k}")
    instances = eval_instances(cfg)
    cells: dict[tuple[str, int], dict[str, Any]] = {}
    (out / "cells").mkdir(exist_ok=True)
    jobs = [(r, j) for j in cfg.variants for r in controllers]
    for r, j in tqdm(jobs, desc="JSBSim cells", disable=not progress):
        path = out / "cells" / f"{r}_on_v{j}.json"
        if path.exists():
            cells[(r, j)] = json.loads(path.read_text())
            continue
        cells[(r, j)] = fly(controllers[r], instances, j)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(cells[(r, j)], indent=1))
        tmp.replace(path)  # a cut run never leaves half a cell
    result = tailoring_table(cfg.task, cfg.variants, cells)
    result["config"] = config
    result["designs"] = {str(k): design_summary(out / f"variant_{k}") for k in cfg.variants}
    (out / "report.json").write_text(json.dumps(result, indent=1))
    plot_heatmap(result, out / "tailoring.png")
    (out / "report.md").write_text(report_md(result, command(cfg, out)))
    return result


def design_summary(out: Path) -> dict[str, Any]:
    """What one variant's design produced, from its files: the identified model's held-out
    error at 1 s and trim terms, evolution's final best and its validation on the model."""
    summary: dict[str, Any] = {}
    if (out / "model.json").exists():
        model = json.loads((out / "model.json").read_text())
        summary["open_loop_1s"] = model["provenance"]["open_loop_errors"]["acceleration"]["1"]
        summary["trim_terms"] = {
            name: c for name, c in model["coefficients"].items() if name.endswith(":1")
        }
    if (out / "evolve" / "evolve.json").exists():
        evolved = json.loads((out / "evolve" / "evolve.json").read_text())
        run = evolved[evolved["deployed"]]
        summary["final_best_fitness_on_model"] = run["best_fitness"][-1]
        summary["validation_fitness_on_model"] = run["validation_fitness_on_model"]
        summary["evaluations"] = run["evaluations"][-1]
    return summary


def command(cfg: TailorConfig, out: Path) -> str:
    v = ",".join(map(str, cfg.variants))
    return (
        f"ultraswarm design tailor --variants {v} --task {cfg.task} --seed {cfg.seed} "
        f"--method {cfg.method} --generations {cfg.generations} --bootstrap {cfg.bootstrap} "
        f"--instances {cfg.instances} --start-speed {cfg.start_speed} "
        f"--model-spread {cfg.model_spread} --eval-instances {cfg.eval_instances} --out {out}"
    )


def _fmt(c: dict[str, Any], digits: int) -> str:
    s = "—" if math.isnan(c["score"]) else f"{c['score']:.{digits}f}"
    return (
        s
        + (f" ({c['crashes']} crash)" if c["crashes"] else "")
        + (f" ({c['incomplete']} incomplete)" if c["incomplete"] > c["crashes"] else "")
    )


def report_md(r: dict[str, Any], cmd: str) -> str:
    vs = r["variants"]
    metric = "eq. 1 (m/s, higher is better)" if r["higher_is_better"] else (
        "eq. 2 (m²/s², lower is better)")  # fmt: skip
    digits = 3 if r["higher_is_better"] else 4
    cfg = r["config"]
    lines = [
        f"# Per-airframe tailoring: coax variants {', '.join(map(str, vs))}, {r['task']} task",
        "",
        f"Reproduce: `{cmd}`",
        "",
        f"Each variant's controller: {cfg['method']}, {cfg['bootstrap']} + {cfg['generations']} "
        f"generations on its own identified model; every cell flies the same "
        f"{cfg['eval_instances']} seeded instances on JSBSim (world seed {cfg['seed']}). "
        f"Cell: {metric}, the mean over the flights that ran their N steps; crashes counted.",
        "",
        "| designed for \\ flown on | " + " | ".join(f"v{j}" for j in vs) + " |",
        "|---|" + "---|" * len(vs),
    ]
    for row, cells in r["table"].items():
        name = "PID (baseline)" if row == "pid" else row
        texts = [_fmt(cells[str(j)], digits) for j in vs]
        texts = [f"**{t}**" if row == f"v{j}" else t for t, j in zip(texts, vs, strict=True)]
        lines.append(f"| {name} | " + " | ".join(texts) + " |")
    lines += [
        "",
        "Per helicopter (column): its own controller against the other variants' controllers:",
        "",
        f"| flown on | own | others' mean | own − others | own's rank of {len(vs)} | PID |",
        "|---|---|---|---|---|---|",
    ]
    for j in vs:
        c = r["columns"][str(j)]
        pid = "" if c["pid"] is None else f"{c['pid']:.{digits}f}"
        lines.append(
            f"| v{j} | {c['own']:.{digits}f} | {c['others_mean']:.{digits}f} | "
            f"{c['own_minus_others']:+.{digits}f} | {c['own_rank']} | {pid} |"
        )
    lines += [
        "",
        f"Diagonal mean {r['diagonal_mean']:.{digits}f}, off-diagonal mean "
        f"{r['off_diagonal_mean']:.{digits}f}; the own controller beats the others' mean on "
        f"{r['columns_own_better']} of {len(vs)} helicopters and is the best on "
        f"{r['columns_own_best']}. Crashes: {r['crashes_diagonal']} on the diagonal, "
        f"{r['crashes_off_diagonal']} off it.",
        "",
        "Interaction (the designed rows' table less its row and column means): on the diagonal "
        + ", ".join(f"{x:+.{digits}f}" for x in r["interaction_diagonal"])
        + f", mean {r['interaction_diagonal_mean']:+.{digits}f}, against an RMS of "
        f"{r['interaction_off_diagonal_rms']:.{digits}f} off it "
        f"({'positive' if r['higher_is_better'] else 'negative'} on the diagonal: the own "
        "helicopter flown better than the controller's and the helicopter's averages predict).",
        "",
        "![tailoring](tailoring.png)",
    ]
    designs = r.get("designs", {})
    if any(designs.values()):
        lines += [
            "",
            "## The designs",
            "",
            "| variant | model open loop at 1 s: vel (m/s), rates (rad/s) | final best on its "
            "model | on validation instances | evaluations |",
            "|---|---|---|---|---|",
        ]
        for k, d in designs.items():
            e = d.get("open_loop_1s", {})
            lines.append(
                f"| v{k} | {e.get('vel_mps', math.nan):.3f}, {e.get('rate_radps', math.nan):.3f} "
                f"| {d.get('final_best_fitness_on_model', math.nan):.4f} "
                f"| {d.get('validation_fitness_on_model', math.nan):.4f} "
                f"| {d.get('evaluations', 0)} |"
            )
    return "\n".join(lines) + "\n"


def plot_heatmap(r: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    vs, rows = r["variants"], list(r["table"])
    m = np.array([[r["table"][row][str(j)]["score"] for j in vs] for row in rows])
    fig, ax = plt.subplots(figsize=(1.3 * len(vs) + 2.5, 0.9 * len(rows) + 1.8))
    cmap = "viridis" if r["higher_is_better"] else "viridis_r"  # bright = better, both tasks
    im = ax.imshow(m, cmap=cmap, aspect="auto")
    digits = 3 if r["higher_is_better"] else 4
    dark = np.asarray(im.to_rgba(m))[..., :3] @ np.array([0.3, 0.59, 0.11]) < 0.5
    for a, row in enumerate(rows):
        for b, j in enumerate(vs):
            c = r["table"][row][str(j)]
            text = "—" if math.isnan(c["score"]) else f"{c['score']:.{digits}f}"
            if c["crashes"]:
                text += f"\n{c['crashes']} crash"
            ax.text(b, a, text, ha="center", va="center", fontsize=8,
                    color="white" if dark[a, b] else "black")  # fmt: skip
            if row == f"v{j}":
                ax.add_patch(Rectangle((b - 0.5, a - 0.5), 1, 1, fill=False, lw=2.5, ec="red"))
    ax.set_xticks(range(len(vs)), [f"v{j}" for j in vs])
    ax.set_yticks(range(len(rows)), ["PID" if x == PID else x for x in rows])
    ax.set_xlabel("flown on variant (JSBSim)")
    ax.set_ylabel("designed for variant")
    metric = "eq. 1 (m/s)" if r["higher_is_better"] else "eq. 2 (m²/s²)"
    fig.colorbar(im, ax=ax, label=metric)
    ax.set_title(f"coax tailoring, {r['task']} task: own controller outlined")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tailor_cli(args: argparse.Namespace) -> None:
    cfg = TailorConfig(
        parse_variants(args.variants), task=args.task, seed=args.seed, method=args.method,
        generations=args.generations, bootstrap=args.bootstrap, instances=args.instances,
        start_speed=args.start_speed, model_spread=args.model_spread,
        eval_instances=args.eval_instances,
    )  # fmt: skip
    run_tailor(cfg, args.out, ray=args.ray)
    print((args.out / "report.md").read_text())


__all__ = ["TailorConfig", "parse_variants", "run_tailor", "tailor_cli", "tailoring_table"]
