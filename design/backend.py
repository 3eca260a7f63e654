"""Where evaluations run: in this process, or fanned out to Ray workers (`--ray`).

Both backends evaluate the same seeded, independent pieces and put the results back in order,
so a run gives identical results on either (tests/unit/test_design_backend.py checks it bit for
bit). On Ray the learned-model population is split into chunks of individuals (one remote task
each, the model shipped once through the object store), and JSBSim validation runs go one task
instance per remote task.

    make_backend(None)      # in-process
    make_backend("local")   # start a Ray cluster on this machine (ray.init with local workers)
    make_backend("auto")    # join the running cluster (`ray start --head` first)
    make_backend("ray://host:10001") or "host:6379"   # a cluster address
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from autopilot.control.neural import NetworkLayout
from design.evolve import Evaluator, model_evaluator
from design.model import AccelModel
from design.tasks import TaskInstances


class LocalBackend:
    name = "local"

    def model_evaluator(self, model: AccelModel, layout: NetworkLayout) -> Evaluator:
        return model_evaluator(model, layout)

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        return [fn(x) for x in items]


def _evaluate_chunk(model: AccelModel, layout: NetworkLayout, genomes: np.ndarray,
                    instances: TaskInstances, heading_only: bool) -> np.ndarray:  # fmt: skip
    from design.learned_sim import evaluate_on_model

    return evaluate_on_model(model, layout, genomes, instances, heading_only=heading_only)


def _call(fn: Callable[[Any], Any], x: Any) -> Any:
    return fn(x)


class RayBackend:
    name = "ray"

    def __init__(self, address: str, chunks: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:  # the optional extra
            raise ValueError("--ray needs the ray extra: pip install -e '.[ray]'") from exc
        self._ray = ray
        if not ray.is_initialized():
            if address == "local":
                ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
        self.chunks = chunks or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._eval = ray.remote(_evaluate_chunk)
        self._call: Any = ray.remote(_call)

    def model_evaluator(self, model: AccelModel, layout: NetworkLayout) -> Evaluator:
        ray = self._ray
        model_ref = ray.put(model)

        def evaluate(
            genomes: np.ndarray, instances: TaskInstances, heading_only: bool
        ) -> np.ndarray:
            parts = np.array_split(np.asarray(genomes), min(self.chunks, len(genomes)))
            refs = [self._eval.remote(model_ref, layout, p, instances, heading_only) for p in parts]
            return np.concatenate(ray.get(refs))

        return evaluate

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        return self._ray.get([self._call.remote(fn, x) for x in items])

    def shutdown(self) -> None:
        self._ray.shutdown()


def make_backend(address: str | None) -> LocalBackend | RayBackend:
    return LocalBackend() if address is None else RayBackend(address)
