"""`ultraswarm design fit LOG... --out model.json`: identification from flight logs.

Training logs are fitted (least squares, then multi-step refinement); held-out logs (`--heldout`)
score the acceleration model against the linear one-step baseline at 0.1, 0.5, 1 and 2 s, and
the plots show both against the recorded flight. Without held-out logs the last 30 % of each
training log is held out. model.json carries the version, airframe, variant and provenance.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from design.flightdata import FlightData, FlightDataError, load_flight_log
from design.identify import (
    HORIZONS_S,
    LinearModel,
    fit_least_squares,
    open_loop_errors,
    refine_multistep,
    simulate_accel,
)
from design.model import AccelModel

HOLD_OUT_FRACTION = 0.3


@dataclass
class FitResult:
    model: AccelModel
    linear: LinearModel
    errors: dict[str, dict[str, dict[str, float]]]  # model name -> horizon -> metric
    held_out: list[FlightData]

    def table(self) -> str:
        """The error table in Markdown (velocity m/s, rates rad/s)."""
        lines = [
            "| horizon | steps | accel. model vel (m/s) | linear vel (m/s) "
            "| accel. model rates (rad/s) | linear rates (rad/s) |",
            "|---|---|---|---|---|---|",
        ]
        for h in self.errors["acceleration"]:
            a, b = self.errors["acceleration"][h], self.errors["linear"][h]
            lines.append(
                f"| {h} s | {int(a['steps'])} | {a['vel_mps']:.4f} | {_fmt(b['vel_mps'])} "
                f"| {a['rate_radps']:.4f} | {_fmt(b['rate_radps'])} |"
            )
        return "\n".join(lines)


def _fmt(x: float) -> str:
    return f"{x:.4f}" if x < 100 else f"{x:.3g} (diverges)"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def split_held_out(data: Sequence[FlightData]) -> tuple[list[FlightData], list[FlightData]]:
    train, test = [], []
    for d in data:
        cut = round(len(d) * (1.0 - HOLD_OUT_FRACTION))
        train.append(d.slice(0, cut))
        test.append(d.slice(cut, len(d)))
    return train, test


def fit_logs(
    logs: Sequence[Path],
    heldout: Sequence[Path] = (),
    airframe: str = "coax",
    variant: int | None = None,
    seed: int = 0,
    refine: bool = True,
) -> FitResult:
    """Fit and score; raises FlightDataError naming a missing, short or unexcited log."""
    if not logs:
        raise FlightDataError("no training flight logs given")
    train = [load_flight_log(p) for p in logs]
    test = [load_flight_log(p) for p in heldout]
    if not test:
        train, test = split_held_out(train)
    model = fit_least_squares(train, airframe=airframe)
    if refine:
        model = refine_multistep(model, train, horizon_s=1.0, segments_per_flight=32, seed=seed)
    linear = LinearModel.fit(train)
    errors = {
        "acceleration": open_loop_errors(lambda d, s, h: simulate_accel(model, d, s, h), test),
        "linear": open_loop_errors(linear.simulate, test),
    }
    model.provenance = {
        "airframe": airframe,
        "variant_seed": variant,
        "training_logs": [{"path": str(p), "sha256_16": _digest(Path(p))} for p in logs],
        "heldout_logs": [{"path": str(p), "sha256_16": _digest(Path(p))} for p in heldout],
        "held_out": "separate logs" if heldout else f"last {HOLD_OUT_FRACTION:.0%} of each log",
        "training_s": sum(d.duration_s for d in train),
        "dt_s": train[0].dt_s,
        "refined_multistep": refine,
        "open_loop_errors": errors,
    }
    return FitResult(model, linear, errors, test)


def write_fit(
    result: FitResult, out: Path, plots_dir: Path | None = None, test: Sequence[FlightData] = ()
) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result.model.to_json(), indent=1))
    (out.with_name(out.stem + "_linear.json")).write_text(json.dumps(result.linear.to_json()))
    if plots_dir is not None:
        plots_dir.mkdir(parents=True, exist_ok=True)
        plot_errors(result, plots_dir / "identification_error.png")
        if result.held_out:
            plot_prediction(result, result.held_out[0], plots_dir / "identification_prediction.png")


def plot_errors(result: FitResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    hs = [float(h) for h in result.errors["acceleration"]]
    for ax, key, label in zip(
        axes, ("vel_mps", "rate_radps"), ("velocity (m/s)", "rates (rad/s)"), strict=True
    ):
        for name, style in (("acceleration", "o-"), ("linear", "s--")):
            ys = [result.errors[name][f"{h:g}"][key] for h in hs]
            ax.semilogy(hs, ys, style, label=name)
        ax.set_xlabel("open-loop horizon (s)")
        ax.set_ylabel(f"RMS error, {label}")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.suptitle("Held-out open-loop error: acceleration model vs linear one-step baseline")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_prediction(result: FitResult, d: FlightData, path: Path, horizon_s: float = 2.0) -> None:
    """Recorded body velocity and rates against 2 s open-loop predictions from a few starts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = round(horizon_s / d.dt_s)
    starts = np.arange(0, max(len(d) - h - 1, 1), h)[:8]
    v_a, w_a = simulate_accel(result.model, d, starts, h)
    with np.errstate(all="ignore"):
        v_l, w_l = result.linear.simulate(d, starts, h)
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    names = ("u (m/s)", "v (m/s)", "w (m/s)", "p (rad/s)", "q (rad/s)", "r (rad/s)")
    end = starts[-1] + h + 1 if len(starts) else len(d)
    t = d.t_s[:end] - d.t_s[0]
    rec = np.hstack([d.vel_frd_mps, d.omega_frd_radps])[:end]
    for i, ax in enumerate(axes.ravel()):
        ax.plot(t, rec[:, i], color="k", lw=1, label="flown")
        for j, s0 in enumerate(starts):
            tt = d.t_s[s0 : s0 + h + 1] - d.t_s[0]
            acc = (v_a if i < 3 else w_a)[j, :, i % 3]
            bound = 3.0 * float(np.abs(rec[:, i]).max()) + 1e-3
            lin = np.clip((v_l if i < 3 else w_l)[j, :, i % 3], -bound, bound)
            ax.plot(tt, acc, color="C0", lw=1.2, label="acceleration model" if j == 0 else None)
            ax.plot(tt, lin, color="C3", lw=0.8, ls="--", label="linear" if j == 0 else None)
        ax.set_title(names[i], fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"Held-out flight, {horizon_s:g} s open-loop predictions ({Path(d.source).name})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def load_model(path: Path) -> AccelModel:
    try:
        doc: dict[str, Any] = json.loads(Path(path).read_text())
        return AccelModel.from_json(doc)
    except (OSError, json.JSONDecodeError, KeyError, ValueError) as exc:
        raise ValueError(f"{path}: not a usable model file ({exc})") from exc


__all__ = ["HORIZONS_S", "FitResult", "fit_logs", "load_model", "write_fit"]
