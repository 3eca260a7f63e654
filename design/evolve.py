"""Evolution of the modular network on the learned model.

The paper's evolution strategy, exactly: population 33, elite 10; every generation each
individual is evaluated, the 23 worst are replaced by mutated copies of the 10 best (copy
i goes to elite i % 10), each weight of a copy plus N(0, 0.01); no recombination; the first
population small random weights (N(0, INIT_SIGMA)). Incremental: first `bootstrap` generations
on heading error alone (only the yaw module's weights mutate then: the other modules stay at
their small initial weights, i.e. near-centred controls), then the task with every weight.

Each generation is scored on fresh task instances drawn from (seed, generation), K of them, so
an individual is never tuned to one chain. CMA-ES (the `cma` package) runs beside it on the
same instances and the same number of evaluations (33 per generation). Same seed, same result;
the run checkpoints after every generation and resumes from the checkpoint bit for bit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from autopilot.control.neural import NetworkLayout
from design.model import AccelModel
from design.tasks import TaskConfig, TaskInstances, make_instances

POPULATION = 33
ELITE = 10
SIGMA = 0.01  # mutation: N(0, 0.01) per weight
INIT_SIGMA = 0.05  # the first population's "small random weights"
METHODS = ("es", "cma")


class Evaluator(Protocol):
    """Fitness (P,) of genomes (P, G) on the instances (mean over them), to maximise."""

    def __call__(
        self, genomes: np.ndarray, instances: TaskInstances, heading_only: bool
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class EvolutionConfig:
    task: TaskConfig
    method: str = "es"
    generations: int = 100  # task generations, after the bootstrap
    bootstrap: int = 20  # yaw-bootstrap generations
    instances: int = 4  # task instances per generation
    hidden: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method {self.method!r}: expected one of {METHODS}")
        if self.generations < 0 or self.bootstrap < 0 or self.instances < 1:
            raise ValueError(f"bad evolution config {self}")

    @property
    def total_generations(self) -> int:
        return self.bootstrap + self.generations

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["task"] = asdict(self.task)
        return d


@dataclass
class EvolutionState:
    """Everything a run needs to go on: the population, the generator, the history."""

    generation: int
    population: np.ndarray  # (33, G)
    rng_state: dict[str, Any]
    best_fitness: list[float] = field(default_factory=list)
    mean_fitness: list[float] = field(default_factory=list)
    evaluations: list[int] = field(default_factory=list)
    best_genome: np.ndarray | None = None
    cma_state: bytes | None = None


def instances_for(config: EvolutionConfig, generation: int) -> TaskInstances:
    """The fresh instances of one generation (seeded by run seed and generation)."""
    return make_instances(config.task, config.seed * 100_003 + generation, config.instances)


def es_next_population(
    population: np.ndarray, fitness: np.ndarray, rng: np.random.Generator, mask: np.ndarray
) -> np.ndarray:
    """The paper's step: keep the 10 best (in fitness order), replace the 23 worst by copies of
    them (worst-but-one ... in turn), each copy plus N(0, SIGMA) on the weights mask selects."""
    order = np.argsort(-fitness, kind="stable")
    elite = population[order[:ELITE]]
    children = elite[np.arange(POPULATION - ELITE) % ELITE].copy()
    children += mask * rng.normal(0.0, SIGMA, children.shape)
    return np.vstack([elite, children])


def initial_state(config: EvolutionConfig, layout: NetworkLayout) -> EvolutionState:
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0xE5]))
    pop = rng.normal(0.0, INIT_SIGMA, (POPULATION, layout.genome_size))
    return EvolutionState(0, pop, dict(rng.bit_generator.state))


class Evolution:
    """One run; `run()` goes on from wherever its state is (fresh or a checkpoint)."""

    def __init__(
        self,
        config: EvolutionConfig,
        evaluate: Evaluator,
        checkpoint: Path | None = None,
        state: EvolutionState | None = None,
    ) -> None:
        self.config = config
        self.layout = NetworkLayout(config.task.task, config.hidden)
        self.evaluate = evaluate
        self.checkpoint = checkpoint
        self.state = state or initial_state(config, self.layout)
        self._yaw_mask = np.zeros(self.layout.genome_size)
        self._yaw_mask[self.layout.slice_of("yaw")] = 1.0
        self._cma: Any = None

    # -- the paper's ES -------------------------------------------------------------------------
    def _es_generation(self, g: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        st = self.state
        bootstrap = g < self.config.bootstrap
        fit = self.evaluate(st.population, instances_for(self.config, g), bootstrap)
        mask = self._yaw_mask if bootstrap else np.ones(self.layout.genome_size)
        best = st.population[int(np.argmax(fit))].copy()
        st.population = es_next_population(st.population, fit, rng, mask)
        return fit, best

    # -- CMA-ES at the same budget --------------------------------------------------------------
    def _cma_generation(self, g: int) -> tuple[np.ndarray, np.ndarray]:
        import pickle

        st = self.state
        if g < self.config.bootstrap:
            # The same yaw bootstrap, by CMA-ES on the yaw weights only.
            sl = self.layout.slice_of("yaw")
            es = self._cma_for("yaw", st.population[0][sl], g)
            xs = np.array(es.ask())
            genomes = np.tile(st.population[0], (POPULATION, 1))
            genomes[:, sl] = xs
            fit = self.evaluate(genomes, instances_for(self.config, g), True)
        else:
            es = self._cma_for("all", st.population[0], g)
            genomes = np.array(es.ask())
            fit = self.evaluate(genomes, instances_for(self.config, g), False)
            xs = genomes
        es.tell(list(xs), list(-fit))
        best = genomes[int(np.argmax(fit))].copy()
        if g == self.config.bootstrap - 1 or g >= self.config.bootstrap:
            # The mean carries the search on; population[0] holds it between phases.
            mean = np.asarray(es.mean)
            if g < self.config.bootstrap:
                st.population[0][self.layout.slice_of("yaw")] = mean
            else:
                st.population[0] = mean
        st.cma_state = pickle.dumps((self._cma_phase, es))
        return fit, best

    _cma_phase: str = ""

    def _cma_for(self, phase: str, x0: np.ndarray, g: int) -> Any:
        import pickle

        import cma

        if self._cma is None and self.state.cma_state is not None:
            self._cma_phase, self._cma = pickle.loads(self.state.cma_state)
        if self._cma is None or self._cma_phase != phase:
            opts = {
                "popsize": POPULATION,
                "seed": int(self.config.seed * 7919 + g + 1),
                "verbose": -9,
                "CMA_diagonal": False,
            }
            self._cma = cma.CMAEvolutionStrategy(list(x0), INIT_SIGMA, opts)
            self._cma_phase = phase
        return self._cma

    # -- the loop -------------------------------------------------------------------------------
    def run(
        self, progress: bool = False, on_generation: Callable[[int], None] | None = None
    ) -> EvolutionState:
        st = self.state
        total = self.config.total_generations
        rng = np.random.default_rng()
        rng.bit_generator.state = st.rng_state
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(
                total=total, initial=st.generation, desc=f"evolve {self.config.method}", unit="gen"
            )
        while st.generation < total:
            g = st.generation
            if self.config.method == "es":
                fit, best = self._es_generation(g, rng)
            else:
                fit, best = self._cma_generation(g)
            st.generation += 1
            st.rng_state = dict(rng.bit_generator.state)
            st.best_fitness.append(float(np.max(fit)))
            st.mean_fitness.append(float(np.mean(fit)))
            st.evaluations.append((st.evaluations[-1] if st.evaluations else 0) + len(fit))
            if g >= self.config.bootstrap or st.best_genome is None:
                st.best_genome = best
            if self.checkpoint is not None:
                save_checkpoint(self.checkpoint, self.config, st)
            if bar is not None:
                bar.set_postfix(
                    best=f"{st.best_fitness[-1]:.3f}",
                    phase="yaw" if g < self.config.bootstrap else "task",
                )
                bar.update(1)
            if on_generation is not None:
                on_generation(g)
        if bar is not None:
            bar.close()
        return st

    def champion(self) -> np.ndarray:
        """The genome to deploy: the ES's best elite (population[0] after the last step is the
        best of the last generation), CMA-ES's distribution mean."""
        return np.array(self.state.population[0])


def save_checkpoint(path: Path, config: EvolutionConfig, st: EvolutionState) -> None:
    """Atomically write the run's state (npz beside a JSON of the config and history)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(
        tmp,
        population=st.population,
        best_genome=st.best_genome if st.best_genome is not None else np.zeros(0),
        cma_state=np.frombuffer(st.cma_state or b"", dtype=np.uint8),
        meta=np.frombuffer(
            json.dumps(
                {
                    "config": config.to_json(),
                    "generation": st.generation,
                    "rng_state": st.rng_state,
                    "best_fitness": st.best_fitness,
                    "mean_fitness": st.mean_fitness,
                    "evaluations": st.evaluations,
                }
            ).encode(),
            dtype=np.uint8,
        ),
    )
    tmp.replace(path)


def load_checkpoint(path: Path, config: EvolutionConfig) -> EvolutionState:
    """The state saved at path; ValueError when it was written by a run of another config."""
    with np.load(path) as z:
        meta = json.loads(z["meta"].tobytes().decode())
        if meta["config"] != config.to_json():
            raise ValueError(
                f"checkpoint {path} belongs to another run: {meta['config']} != {config.to_json()}"
            )
        best = z["best_genome"]
        cma_bytes = z["cma_state"].tobytes()
        return EvolutionState(
            generation=int(meta["generation"]),
            population=z["population"].copy(),
            rng_state=meta["rng_state"],
            best_fitness=list(meta["best_fitness"]),
            mean_fitness=list(meta["mean_fitness"]),
            evaluations=list(meta["evaluations"]),
            best_genome=best.copy() if best.size else None,
            cma_state=cma_bytes or None,
        )


def model_evaluator(model: AccelModel, layout: NetworkLayout) -> Evaluator:
    """Evaluation on the learned model in this process."""
    from design.learned_sim import evaluate_on_model

    def evaluate(genomes: np.ndarray, instances: TaskInstances, heading_only: bool) -> np.ndarray:
        return evaluate_on_model(model, layout, genomes, instances, heading_only=heading_only)

    return evaluate


def plot_fitness(
    histories: dict[str, EvolutionState], bootstrap: int, path: Path, title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, st in histories.items():
        gens = np.arange(1, len(st.best_fitness) + 1)
        line = ax.plot(gens, st.best_fitness, label=f"{name} best")[0]
        ax.plot(gens, st.mean_fitness, ls=":", color=line.get_color(), label=f"{name} mean")
    if bootstrap:
        ax.axvline(bootstrap + 0.5, color="grey", lw=0.8)
        ax.text(bootstrap + 1, ax.get_ylim()[0], " task", va="bottom", color="grey")
    ax.set_xlabel("generation (33 evaluations each)")
    ax.set_ylabel("fitness (to maximise)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def generations_to_reach(st: EvolutionState, target: float, bootstrap: int) -> float:
    """Evaluations (in the task phase) until the generation best first reaches target."""
    for g, f in enumerate(st.best_fitness):
        if g >= bootstrap and f >= target:
            return float(st.evaluations[g] - (st.evaluations[bootstrap - 1] if bootstrap else 0))
    return math.inf
