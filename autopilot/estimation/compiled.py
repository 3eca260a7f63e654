"""The compiled filter cores (numba kernels of autopilot.estimation.kernels) and whether they
can run here.

    status = compiler_status()     # CompilerStatus(available, detail, error)
    core = CompiledCore("srukf")   # the FilterCore interface of autopilot.estimation.cores

numba is an optional dependency (the `compiled` extra): without it, or when its kernels cannot be
compiled or cached, compiler_status() (or CompiledUnavailable from a core) says why and
NavigationFilter runs the numpy forms. A form's kernels are compiled with explicit types when its
first core is made and cached on disk beside their source (or, in a read-only install, in numba's
per-user cache; NUMBA_CACHE_DIR moves it); `make setup` compiles all of them once (`python -m
autopilot.estimation`), so an autopilot loads them and never compiles at start.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from autopilot.estimation.cores import FILTER_FORMS, MEASUREMENT_DIM, ProcessNoise, merwe_weights
from autopilot.estimation.process_model import STATE_DIM
from autopilot.estimation.sqrt_ukf import upper_sqrt


@dataclass(frozen=True)
class CompilerStatus:
    """available: the compiled cores can run; detail: the compiler and its version, or in a few
    words why not (it goes into a STATUSTEXT); error: the full error, if there was one."""

    available: bool
    detail: str
    error: str = ""


@functools.cache
def _load() -> tuple[ModuleType | None, CompilerStatus]:
    try:
        import numba
    except ImportError:
        return None, CompilerStatus(False, "numba not installed")
    try:
        from autopilot.estimation import kernels
    except RuntimeError as exc:  # numba: no writable cache location ("cannot cache function")
        return None, CompilerStatus(False, "no numba cache dir", str(exc))
    except Exception as exc:  # a numba/numpy mismatch: fly numpy, say why
        return None, CompilerStatus(False, "numba failed", f"{type(exc).__name__}: {exc}")
    return kernels, CompilerStatus(True, f"numba {numba.__version__}")


def compiler_status() -> CompilerStatus:
    """Whether the compiled cores can run in this process (the first call imports numba and the
    kernels' module; each form's kernels load when a core of that form is first made)."""
    return _load()[1]


class CompiledUnavailable(RuntimeError):
    """The compiled cores cannot run here: status says why."""

    def __init__(self, status: CompilerStatus) -> None:
        super().__init__(f"{status.detail}: {status.error}" if status.error else status.detail)
        self.status = status


def load_form(form: str) -> tuple[Any, Any]:
    """The compiled predict and fuse kernels of form; CompiledUnavailable when numba is absent
    or cannot compile them."""
    kernels, status = _load()
    if kernels is None:
        raise CompiledUnavailable(status)
    try:
        pair: tuple[Any, Any] = kernels.load(form)
    except Exception as exc:  # an LLVM or typing failure on this platform
        failed = CompilerStatus(False, "numba failed to compile", f"{type(exc).__name__}: {exc}")
        raise CompiledUnavailable(failed) from exc
    return pair


def load_all() -> CompilerStatus:
    """Compile (or load) every form's kernels now: what `python -m autopilot.estimation`, `make
    setup` and a test session do first, so that no autopilot compiles at start."""
    try:
        for form in FILTER_FORMS:
            load_form(form)
    except CompiledUnavailable as exc:
        return exc.status
    return compiler_status()


class CompiledCore:
    """A FilterCore whose predict and fuse are one compiled call each. The square-root form keeps
    the upper factor U of P (P = U^T U)."""

    compiled = True

    def __init__(self, form: str) -> None:
        self.form = form
        self._predict, self._fuse = load_form(form)
        self._square_root = form == "srukf"
        weights = merwe_weights(STATE_DIM)
        self._wm, self._wc, self._spread = weights.wm, weights.wc, weights.spread
        if self._wc.min() < 0.0:
            raise ValueError("the compiled cores need non-negative covariance weights")
        self.x = np.zeros(STATE_DIM)
        self._m = np.eye(STATE_DIM)  # P, or U for the square-root form
        self.y, self.S = np.zeros(0), np.zeros((0, 0))

    @property
    def P(self) -> np.ndarray:
        return self._m.T @ self._m if self._square_root else self._m

    @P.setter
    def P(self, value: np.ndarray) -> None:
        value = np.array(value, dtype=float)
        self._m = np.ascontiguousarray(upper_sqrt(value)) if self._square_root else value

    @property
    def x(self) -> np.ndarray:
        return self._x

    @x.setter
    def x(self, value: np.ndarray) -> None:
        self._x = np.array(value, dtype=float)

    def predict(
        self,
        q_ref: np.ndarray,
        gyro_frd_radps: np.ndarray,
        accel_frd_mps2: np.ndarray,
        dt_s: float,
        noise: ProcessNoise,
    ) -> np.ndarray:
        q_out = np.empty(4)
        status = self._predict(
            self._x,
            self._m,
            q_ref,
            gyro_frd_radps,
            accel_frd_mps2,
            dt_s,
            noise.q_upper if self._square_root else noise.q,
            self._wm,
            self._wc,
            self._spread,
            q_out,
        )
        if status:
            raise np.linalg.LinAlgError(f"{self.form} predict: covariance not positive definite")
        return q_out

    def fuse(
        self,
        kind: int,
        z: np.ndarray,
        r_diag: np.ndarray,
        gate_sd: float,
        q_ref: np.ndarray,
        args: np.ndarray,
    ) -> tuple[bool, float, np.ndarray]:
        m = MEASUREMENT_DIM[kind]
        y, s = np.empty(m), np.empty((m, m))
        q_out = np.empty(4)
        ratio = self._fuse(
            kind,
            self._x,
            self._m,
            q_ref,
            z,
            r_diag,
            gate_sd,
            args,
            self._wm,
            self._wc,
            self._spread,
            y,
            s,
            q_out,
        )
        self.y, self.S = y, s
        if ratio <= 1.0:
            return True, ratio, q_out
        return False, ratio, q_ref
