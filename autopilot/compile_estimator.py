"""`python -m autopilot.compile_estimator`: compile (or load) the estimator's numba kernels now,
build them ahead of time into extension modules (so an autopilot flies them without numba in its
process), and say whether the compiled cores are available here; exit status 0 when they are,
1 when the numpy forms will fly. `make setup` and `make test` run it, so that no autopilot
compiles at start."""

from __future__ import annotations

import sys
import time

from autopilot.estimation import compiled
from autopilot.estimation.cores import FILTER_FORMS


def build_ahead_of_time() -> str:
    """Build every form's missing ahead-of-time module (minutes, once per edit of the kernels)
    and remove the stale ones; what was done, in words. A failure leaves the JIT kernels to fly."""
    from autopilot.estimation import kernels

    built = []
    for form in FILTER_FORMS:
        name = compiled.aot_module_name(form)
        assert name is not None, "numba is importable: its kernels just loaded"
        for stale in compiled.AOT_DIR.glob(f"_aot_{form}_*"):
            if not stale.name.startswith(name + "."):
                stale.unlink()
        if not any(compiled.AOT_DIR.glob(f"{name}.*")):
            try:
                kernels.build_ahead_of_time(form, name, compiled.AOT_DIR)
            except Exception as exc:  # no C compiler, a read-only install: the JIT kernels fly
                return f"ahead-of-time build failed ({type(exc).__name__}: {exc})"
            built.append(form)
    compiled._aot_modules.cache_clear()
    return f"ahead of time: built {', '.join(built)}" if built else "ahead of time: up to date"


def main() -> int:
    t0 = time.perf_counter()
    status = compiled.load_all()
    if not status.available:
        why = f"{status.detail} ({status.error})" if status.error else status.detail
        print(f"compiled filter cores unavailable: {why}; the numpy forms will fly")
        return 1
    aot = "" if status.detail.endswith("AOT") else f"; {build_ahead_of_time()}"
    took_s = time.perf_counter() - t0
    print(f"compiled filter cores ready ({compiled.compiler_status().detail}{aot}, {took_s:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
