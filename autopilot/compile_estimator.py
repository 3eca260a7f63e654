"""`python -m autopilot.compile_estimator`: compile (or load) the estimator's numba kernels now
and say whether the compiled cores are available here; exit status 0 when they are, 1 when the numpy
forms will fly. `make setup` and `make test` run it, so that no autopilot compiles at start."""

from __future__ import annotations

import sys
import time

from autopilot.estimation.compiled import load_all


def main() -> int:
    t0 = time.perf_counter()
    status = load_all()
    took_s = time.perf_counter() - t0
    if not status.available:
        why = f"{status.detail} ({status.error})" if status.error else status.detail
        print(f"compiled filter cores unavailable: {why}; the numpy forms will fly")
        return 1
    print(f"compiled filter cores ready ({status.detail}, {took_s:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
