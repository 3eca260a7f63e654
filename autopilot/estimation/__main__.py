"""`python -m autopilot.estimation`: compile (or load) the estimator's numba kernels now and say
whether the compiled cores are available here; exit status 0 when they are, 1 when the numpy
forms will fly. `make setup` and `make test` run it, so that no autopilot compiles at start."""

from __future__ import annotations

import sys
import time

from autopilot.estimation.compiled import CompiledUnavailable, compiler_status, load_form
from autopilot.estimation.cores import FILTER_FORMS


def main() -> int:
    t0 = time.perf_counter()
    try:
        for form in FILTER_FORMS:
            load_form(form)
    except CompiledUnavailable as exc:
        print(f"compiled filter cores unavailable: {exc}; the numpy forms will fly")
        return 1
    took_s = time.perf_counter() - t0
    print(f"compiled filter cores ready ({compiler_status().detail}, {took_s:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
