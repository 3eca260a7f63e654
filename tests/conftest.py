"""Session set-up shared by every test folder."""

from __future__ import annotations

import pytest


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the estimator's numba kernels into their cache now, if an edit made it stale (a
    no-op without numba): autopilot processes that SITL and contract tests start then load them
    instead of each compiling for tens of seconds while their world waits (`make test` does the
    same first: `make compile`)."""
    from autopilot.estimation.compiled import load_all

    load_all()
