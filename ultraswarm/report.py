"""Regression reports: report.md and report.json per scenario, with plots of the trajectory
against the plan and of commanded against flown velocity (the paper's figures 3 and 4)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ultraswarm.criteria import Truth, Verdict
from ultraswarm.pilot import FlightRecord


def plot_trajectory(path: Path, runs: dict[int, Truth], record: FlightRecord) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, alt) = plt.subplots(1, 2, figsize=(12, 5.5))
    theta = np.linspace(0, 2 * np.pi, 200)
    top.plot(6 * np.sin(theta), 6 * np.cos(theta), color="0.6", lw=1, label="arena (12 m)")
    for sysid, run in runs.items():
        line = top.plot(run["e"], run["n"], lw=1.2, label=f"vehicle {sysid} flown")[0]
        wps = record.waypoints.get(sysid) or []
        if wps:
            w = np.array(wps)
            top.plot(
                w[:, 1],
                w[:, 0],
                "--o",
                color=line.get_color(),
                ms=5,
                lw=0.8,
                label=f"vehicle {sysid} plan",
            )
            for k, p in enumerate(w):
                top.add_patch(
                    plt.Circle((p[1], p[0]), 0.305, fill=False, color=line.get_color(), lw=0.6)
                )
                top.annotate(str(k), (p[1], p[0]), textcoords="offset points", xytext=(4, 4))
        alt.plot(
            run["t_us"] / 1e6, -run["d"], lw=1.2, color=line.get_color(), label=f"vehicle {sysid}"
        )
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.set_aspect("equal")
    top.set_title("trajectory against plan (circles: 0.305 m = 1 ft)")
    top.legend(fontsize=7, loc="upper right")
    alt.set_xlabel("sim time [s]")
    alt.set_ylabel("altitude [m]")
    alt.set_title("altitude")
    alt.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_velocity(path: Path, runs: dict[int, Truth], record: FlightRecord) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for sysid, run in runs.items():
        t = run["t_us"] / 1e6
        for ax, key, name in zip(axes, ("vn", "ve", "vd"), ("north", "east", "down"), strict=True):
            ax.plot(t, run[key], lw=1, label=f"vehicle {sysid} flown")
            ax.set_ylabel(f"v {name} [m/s]")
        for start, end, v, frame in record.velocity_cmds.get(sysid, []):
            if frame != "ned":
                continue
            for ax, comp in zip(axes, v, strict=True):
                ax.plot([start, end], [comp, comp], color="k", lw=1.5)
    axes[0].plot([], [], color="k", lw=1.5, label="commanded")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("sim time [s]")
    axes[0].set_title("commanded against flown velocity")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(
    out: Path,
    name: str,
    verdicts: list[Verdict],
    record: FlightRecord,
    runs: dict[int, Truth],
    error: str,
    wall_s: float,
    sim_s: float,
) -> bool:
    out.mkdir(parents=True, exist_ok=True)
    passed = not error and bool(verdicts) and all(v.passed for v in verdicts)
    plots = []
    if runs:
        plot_trajectory(out / "trajectory.png", runs, record)
        plots.append("trajectory.png")
        if any(record.velocity_cmds.get(i) for i in runs):
            plot_velocity(out / "velocity.png", runs, record)
            plots.append("velocity.png")
    doc = {
        "scenario": name,
        "passed": passed,
        "error": error,
        "wall_s": wall_s,
        "sim_s": sim_s,
        "real_time_factor": sim_s / wall_s if wall_s > 0 else math.nan,
        "criteria": [asdict(v) for v in verdicts],
        "plots": plots,
        "pilot_log": record.log,
        # Per vehicle: (sim time s, mission seq) of each MISSION_ITEM_REACHED the GCS saw.
        "mission_items_reached": {str(i): r for i, r in record.reached.items()},
    }
    (out / "report.json").write_text(json.dumps(doc, indent=2, default=float))
    lines = [f"# {name}: {'PASS' if passed else 'FAIL'}", ""]
    if error:
        lines += [f"**Flight aborted:** {error}", ""]
    lines += [
        f"{sim_s:.1f} s simulated in {wall_s:.1f} s wall "
        f"({doc['real_time_factor']:.1f}x real time)",
        "",
    ]
    lines += [f"- {v.line()}" for v in verdicts]
    lines += [""] + [f"![{p}]({p})" for p in plots]
    logs = [p for p in ("flight.rrd", "flight.tlog") if (out / p).is_file()]
    if logs:
        lines += ["", "Session log: " + ", ".join(f"[{p}]({p})" for p in logs)]
        lines += ["(`rerun flight.rrd`; the tlog for MAVProxy, QGC, `mavlogdump.py`)"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return passed
