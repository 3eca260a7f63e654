"""`python -m design.compile_sim`: compile (or load from its on-disk cache) the learned-model
simulator's numba kernel now, on both tasks, and say whether it runs here; exit status 0 when it
does, 1 when design runs will use the numpy form. `make setup` and `make compile` run it, so that
the first `ultraswarm design` command does not sit silent for the compile (about 16 s)."""

from __future__ import annotations

import sys
import time

import numpy as np

from autopilot.control.neural import NetworkLayout
from design.learned_sim import compiled_status, evaluate_on_model
from design.synthetic import coax_like_model
from design.tasks import TaskConfig, make_instances


def main() -> int:
    ok, detail = compiled_status()
    if not ok:
        print(f"learned-model simulator: numpy form ({detail})")
        return 1
    t0 = time.perf_counter()
    model = coax_like_model()
    for task in ("waypoint", "velocity"):
        layout = NetworkLayout(task)
        cfg = TaskConfig(task, n_steps=2)
        evaluate_on_model(
            model,
            layout,
            np.zeros((1, layout.genome_size)),
            make_instances(cfg, 0, 1),
            compiled=True,
        )
    print(f"learned-model simulator compiled ({detail}, {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
