"""Speed and search figures of the design method (not a test; numbers printed side by side).

    .venv/bin/python bench/bench_design.py throughput [--model model.json]
    .venv/bin/python bench/bench_design.py search --model model.json --seeds 10 --generations 40
    .venv/bin/python bench/bench_design.py ray --controller controller.json --instances 4

throughput: one generation of the paper's ES on the learned model (33 genomes x K instances x
1000 steps) as one batched evaluation, against the same evaluations one individual and one
instance at a time (the same code with P = K = 1), each in both forms of the simulator (the
compiled one where numba runs, and numpy); CPU seconds per generation and the ratios, medians
of --repeats runs.

search: the paper's ES against CMA-ES at the same budget on the same fresh instances per
generation, for each seed; evaluations (task phase) until the generation best first reaches the
each --target (several may be given); median, quartiles and range over the seeds, with how
many reached it, and the final generation best per method.

ray: the JSBSim validation runs of `design evaluate` (one task instance per run, in-process
vehicle) flown in this process, then on a local Ray cluster of 1 and of 2 workers (ray.init
num_cpus); wall seconds, the speed-up against 1 worker, and whether every run's score and
trace are identical to the in-process ones. --repeats repeats each backend (median).

Without --model both use design.synthetic's CoaX-like acceleration model.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from autopilot.control.neural import NetworkLayout
from design.evolve import (
    INIT_SIGMA,
    Evolution,
    EvolutionConfig,
    generations_to_reach,
    model_evaluator,
)
from design.fit import load_model
from design.learned_sim import evaluate_on_model
from design.model import AccelModel
from design.synthetic import coax_like_model
from design.tasks import TaskConfig, make_instances


def _model(path: Path | None) -> AccelModel:
    return coax_like_model() if path is None else load_model(path)


def throughput(model: AccelModel, instances: int, repeats: int, task: str) -> None:
    from design.learned_sim import compiled_status

    layout = NetworkLayout(task)
    cfg = TaskConfig(task, speed_scale=0.3 if task == "velocity" else 1.0)
    genomes = np.random.default_rng(0).normal(0, INIT_SIGMA, (33, layout.genome_size))
    inst = make_instances(cfg, 1, instances)
    forms = [False]
    if compiled_status()[0]:
        forms.insert(0, True)
        evaluate_on_model(model, layout, genomes[:1], _one(inst, 0), compiled=True)  # load it
    times: dict[tuple[str, bool], list[float]] = {}

    def one(genome: np.ndarray, k: int, compiled: bool) -> float:
        return float(
            evaluate_on_model(model, layout, genome[None], _one(inst, k), compiled=compiled)[0]
        )

    for _ in range(repeats):
        for compiled in forms:
            t = time.process_time()
            fb = evaluate_on_model(model, layout, genomes, inst, compiled=compiled)
            times.setdefault(("batched", compiled), []).append(time.process_time() - t)
            t = time.process_time()
            fs = np.array(
                [np.mean([one(g, k, compiled) for k in range(instances)]) for g in genomes]
            )
            times.setdefault(("single", compiled), []).append(time.process_time() - t)
            assert np.allclose(fb, fs, rtol=1e-9, atol=1e-12), "batched and one-at-a-time disagree"
    med = {key: statistics.median(v) for key, v in times.items()}
    print(
        f"{task} task, one generation = 33 genomes x {instances} instance(s) x "
        f"{cfg.n_steps} steps (dt {cfg.dt_s} s), CPU seconds, medians of {repeats}:"
    )
    names = {True: "compiled", False: "numpy"}
    rows = [(f"batched, {names[c]}", med[("batched", c)]) for c in forms]
    rows += [(f"one at a time, {names[c]}", med[("single", c)]) for c in forms]
    for name, seconds in rows:
        print(f"  {name:40s} {seconds:8.3f} s")
    best = med[("batched", forms[0])]
    ratios = [(f"one at a time numpy / batched {names[forms[0]]}", med[("single", False)] / best)]
    if len(forms) == 2:
        ratios += [
            ("batched numpy / batched compiled", med[("batched", False)] / best),
            ("one at a time compiled / batched compiled", med[("single", True)] / best),
        ]
    for name, ratio in ratios:
        print(f"  ratio {name:34s} {ratio:8.1f} x")
    print(f"  compiled form: {compiled_status()[1]}")


def _one(inst, k):
    from design.tasks import TaskInstances

    return TaskInstances(
        inst.config,
        inst.start_ned_m[k : k + 1],
        inst.yaw_ref_rad[k : k + 1],
        None if inst.waypoints is None else inst.waypoints[k : k + 1],
        None if inst.commands is None else inst.commands[k : k + 1],
    )


def search(model: AccelModel, seeds: int, generations: int, bootstrap: int, instances: int,
           targets: list[float], task: str) -> None:  # fmt: skip
    from tqdm import tqdm

    layout = NetworkLayout(task)
    evaluate = model_evaluator(model, layout)
    cfg_task = TaskConfig(task, speed_scale=0.3 if task == "velocity" else 1.0)
    reached: dict[tuple[str, float], list[float]] = {}
    finals: dict[str, list[float]] = {"es": [], "cma": []}
    for seed in tqdm(range(seeds), desc="seeds"):
        for method in ("es", "cma"):
            cfg = EvolutionConfig(cfg_task, method, generations, bootstrap, instances, seed=seed)
            st = Evolution(cfg, evaluate).run()
            for target in targets:
                reached.setdefault((method, target), []).append(
                    generations_to_reach(st, target, bootstrap)
                )
            finals[method].append(float(np.median(st.best_fitness[-5:])))
    print(
        f"{task} task, budget {generations} x 33 evaluations after {bootstrap} bootstrap "
        f"generations, {instances} instance(s) per generation, {seeds} seeds:"
    )
    for target in targets:
        print(f" target fitness {target} (generation best):")
        for method, name in (("es", "paper ES (33/10/23, sigma 0.01)"), ("cma", "CMA-ES (pop 33)")):
            r = np.array(reached[(method, target)])
            ok = r[np.isfinite(r)]
            q = np.percentile(ok, [0, 25, 50, 75, 100]) if len(ok) else [math.nan] * 5
            print(f"  {name:34s} reached {len(ok):2d}/{seeds}; evaluations to target median "
                  f"{q[2]:.0f} (quartiles {q[1]:.0f}..{q[3]:.0f}, "
                  f"range {q[0]:.0f}..{q[4]:.0f})")  # fmt: skip
    for method, name in (("es", "paper ES"), ("cma", "CMA-ES")):
        f = finals[method]
        print(f" {name}: final best (median of the last 5 generations) median "
              f"{statistics.median(f):.3f}, range {min(f):.3f}..{max(f):.3f}")  # fmt: skip


def ray_validation(controller_path: Path, task: str, instances: int, repeats: int) -> None:
    import ray

    from autopilot.control.neural import parse_controller_file
    from design.backend import LocalBackend, RayBackend
    from design.evaluate import evaluate_on_jsbsim
    from design.pipeline import EVAL_SEED_OFFSET, task_config

    controller = parse_controller_file(controller_path.read_text(), "coax")
    inst = make_instances(task_config(task, "coax"), EVAL_SEED_OFFSET, instances)

    def fly(backend) -> tuple[float, list]:
        t = time.perf_counter()
        runs = evaluate_on_jsbsim(controller, inst, "coax", 1, 0, map_fn=backend.map)
        return time.perf_counter() - t, runs

    def same(a: list, b: list) -> bool:
        return all(
            x.fitness == y.fitness and np.array_equal(x.trace_pos_ned_m, y.trace_pos_ned_m)
            and np.array_equal(x.trace_vel_ned_mps, y.trace_vel_ned_mps)
            for x, y in zip(a, b, strict=True)
        )  # fmt: skip

    walls: dict[str, list[float]] = {}
    runs: dict[str, list] = {}
    fly(LocalBackend())  # warm this process as the workers are warmed below
    for _ in range(repeats):
        w, runs["in-process"] = fly(LocalBackend())
        walls.setdefault("in-process", []).append(w)
    for workers in (1, 2):
        name = f"ray, {workers} worker(s)"
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)  # fmt: skip
        backend = RayBackend("local")
        try:
            fly(backend)  # warm the workers (imports, JSBSim load) before timing
            for _ in range(repeats):
                w, runs[name] = fly(backend)
                walls.setdefault(name, []).append(w)
        finally:
            backend.shutdown()
    print(
        f"{task} task, {instances} JSBSim validation runs (coax variant 1, {controller_path}), "
        f"wall seconds, medians of {repeats}:"
    )
    one = statistics.median(walls["ray, 1 worker(s)"])
    for name, times in walls.items():
        m = statistics.median(times)
        print(f"  {name:20s} {m:8.1f} s   speed-up against 1 worker {one / m:5.2f} x   "
              f"identical to in-process: {same(runs[name], runs['in-process'])}")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("what", choices=("throughput", "search", "ray"))
    p.add_argument("--controller", type=Path, default=Path("design/controllers/coax_velocity.json"))
    p.add_argument("--model", type=Path, default=None)
    p.add_argument("--task", choices=("waypoint", "velocity"), default="waypoint")
    p.add_argument("--instances", type=int, default=1)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--generations", type=int, default=40)
    p.add_argument("--bootstrap", type=int, default=10)
    p.add_argument("--target", type=float, nargs="+", default=[-0.3])
    a = p.parse_args()
    if a.what == "ray":
        ray_validation(a.controller, a.task, a.instances, a.repeats)
        return
    model = _model(a.model)
    if a.what == "throughput":
        throughput(model, a.instances, a.repeats, a.task)
    else:
        search(model, a.seeds, a.generations, a.bootstrap, a.instances, a.target, a.task)


if __name__ == "__main__":
    main()
