"""Many regression runs at once: scenarios x seeds, flown in parallel local processes (or as tasks
on a Ray cluster), one summary table and the failures listed.

Each run is a whole SITL process tree of its own (its own ports, its own report directory), so
runs share nothing but the machine; a run's verdicts do not depend on what else is flying.
"""

from __future__ import annotations

import multiprocessing
import statistics
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from sitl.parent_death import die_with_parent


@dataclass(frozen=True)
class Run:
    """One flight: a scenario (file or shipped name) and the seed that replaces the scenario's
    (None: the scenario's own). The seed draws the airframe variants, the sensor noise and the
    GCS-link faults."""

    scenario: str
    seed: int | None = None

    def label(self) -> str:
        return self.scenario if self.seed is None else f"{self.scenario} seed {self.seed}"


class Outcome(Protocol):
    name: str
    passed: bool
    error: str
    sim_s: float
    wall_s: float

    @property
    def verdicts(self) -> Sequence[Any]: ...


OutcomeT = TypeVar("OutcomeT", bound=Outcome)


def parse_seeds(text: str) -> list[int]:
    """'1-100', '7' or '1-3,10,20-22' -> the seeds in that order, each once. ValueError, naming
    the part, for anything else (a reversed range, a negative seed, not a number)."""
    seeds: list[int] = []
    for part in text.split(","):
        first, dash, last = part.strip().partition("-")
        try:
            lo, hi = int(first), int(last) if dash else int(first)
        except ValueError:
            raise ValueError(f"seeds {text!r}: {part!r} is not N or N-M") from None
        if lo < 0 or hi < lo:
            raise ValueError(f"seeds {text!r}: {part!r} is not a range of seeds >= 0")
        seeds.extend(s for s in range(lo, hi + 1) if s not in seeds)
    return seeds


def fly_all(
    runs: Sequence[Run],
    fly: Callable[[Run], OutcomeT],
    *,
    jobs: int = 1,
    ray_address: str | None = None,
    on_done: Callable[[Run, OutcomeT], None] = lambda _r, _o: None,
) -> list[OutcomeT]:
    """Fly every run and return the outcomes in the order of runs. jobs > 1: that many local
    worker processes; ray_address: as tasks on that Ray cluster (whose workers must have this
    project installed). on_done is called in this process as each run ends. fly must be a
    picklable callable (a module-level function, or a functools.partial of one)."""
    if jobs < 1:
        raise ValueError(f"jobs {jobs}: at least 1")
    if ray_address is not None:
        return _fly_on_ray(runs, fly, ray_address, on_done)
    if jobs == 1:
        outcomes = []
        for run in runs:
            outcomes.append(fly(run))
            on_done(run, outcomes[-1])
        return outcomes
    # spawn, not fork: the workers start clean (no GCS threads or sockets of this process).
    context = multiprocessing.get_context("spawn")
    # Each worker ends with this process (and its SITL with the worker: sitl_process).
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=die_with_parent())
    with pool:
        futures: dict[Future[OutcomeT], int] = {pool.submit(fly, r): i for i, r in enumerate(runs)}
        done: dict[int, OutcomeT] = {}
        try:
            for future in as_completed(futures):
                i = futures[future]
                done[i] = future.result()
                on_done(runs[i], done[i])
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [done[i] for i in range(len(runs))]


def _fly_on_ray(
    runs: Sequence[Run],
    fly: Callable[[Run], OutcomeT],
    address: str,
    on_done: Callable[[Run, OutcomeT], None],
) -> list[OutcomeT]:
    try:
        import ray
    except ImportError:
        raise RuntimeError(
            "--ray needs Ray: install the project's ray extra (pip install -e '.[ray]')"
        ) from None
    ray.init(address=address, ignore_reinit_error=True)
    remote = ray.remote(fly)
    refs = {remote.remote(r): i for i, r in enumerate(runs)}
    done: dict[int, OutcomeT] = {}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        i = refs[ready[0]]
        done[i] = ray.get(ready[0])
        on_done(runs[i], done[i])
    return [done[i] for i in range(len(runs))]


def summary(runs: Sequence[Run], outcomes: Sequence[Outcome]) -> str:
    """One line per scenario (runs, passed, failed, median sim and wall seconds of its runs),
    then every failed run with what failed."""
    by_scenario: dict[str, list[tuple[Run, Outcome]]] = {}
    for run, outcome in zip(runs, outcomes, strict=True):
        by_scenario.setdefault(run.scenario, []).append((run, outcome))
    width = max(len("scenario"), *(len(s) for s in by_scenario))
    lines = [
        f"{'scenario':<{width}} {'runs':>5} {'passed':>7} {'failed':>7} {'sim s':>7} {'wall s':>7}"
    ]
    for name, pairs in by_scenario.items():
        passed = sum(o.passed for _r, o in pairs)
        sim_s = statistics.median(o.sim_s for _r, o in pairs)
        wall_s = statistics.median(o.wall_s for _r, o in pairs)
        lines.append(
            f"{name:<{width}} {len(pairs):>5} {passed:>7} {len(pairs) - passed:>7} "
            f"{sim_s:>7.1f} {wall_s:>7.1f}"
        )
    failed = [(r, o) for r, o in zip(runs, outcomes, strict=True) if not o.passed]
    total = len(outcomes)
    lines.append(f"{total - len(failed)} of {total} run(s) passed, {len(failed)} failed")
    for run, outcome in failed:
        lines.append(f"FAILED {run.label()}")
        if outcome.error:
            lines.append(f"  error: {outcome.error}")
        for verdict in outcome.verdicts:
            if not verdict.passed:
                lines.append(f"  {verdict.line()}")
    return "\n".join(lines)
