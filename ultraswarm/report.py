"""Regression reports: report.md and report.json per scenario, with plots of the trajectory
against the plan and of commanded against flown velocity (the paper's figures 3 and 4); a run of
several vehicles adds the flock summary (gcs/flock_metrics.py on the truth) and distance.png
(separation, spacing, polarisation and connectedness over time)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from gcs import flock_metrics as fm
from sitl.crash import ROTOR_RADIUS_M
from sitl.scenario import ARENA_HEIGHT_M, ARENA_RADIUS_M
from ultraswarm.criteria import Flown, Stacked, TaskScore, Truth, Verdict, score_task, stack
from ultraswarm.pilot import FlightRecord

FLOCK_RADIUS_M = 3.0  # neighbours within this count as connected (FLK_NB_RAD's default)
KEEP_OUT_M = 1.0  # SEP_KEEPOUT's default, drawn for reference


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


def task_scores(runs: dict[int, Truth], record: FlightRecord) -> list[tuple[int, TaskScore]]:
    """Every task episode flown, scored on truth, in the order of the vehicles."""
    out = []
    for sysid, run in runs.items():
        for k in range(len(record.tasks.get(sysid) or [])):
            out.append((sysid, score_task(Flown(sysid, run, runs, record, []), k)))
    return out


def _label(sysid: int, sc: TaskScore) -> str:
    return f"vehicle {sysid}: {sc.flight.label}" if sc.flight.label else f"vehicle {sysid}"


def plot_task_waypoints(path: Path, scores: list[tuple[int, TaskScore]]) -> None:
    """The paper's Fig. 3: each waypoint episode from above, side by side (the chain, its 1 ft
    circles, the track flown on truth)."""
    import matplotlib

    from design.tasks import VISIT_RADIUS_M

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(scores), figsize=(6 * len(scores), 6), squeeze=False)
    for ax, (sysid, sc) in zip(axes[0], scores, strict=True):
        wps = sc.waypoints_ned_m
        start = sc.pos[0]
        ax.plot([start[1], *wps[:, 1]], [start[0], *wps[:, 0]], "--", color="0.5", lw=0.8)
        for k, (p, miss) in enumerate(zip(wps, sc.misses_m, strict=True)):
            hit = miss <= VISIT_RADIUS_M
            ax.add_patch(
                plt.Circle((p[1], p[0]), VISIT_RADIUS_M, fill=hit, alpha=0.35 if hit else 1.0,
                           color="tab:green" if hit else "tab:red", lw=1.0)
            )  # fmt: skip
            ax.annotate(f"{k + 1}: {miss:.2f} m", (p[1], p[0]), textcoords="offset points",
                        xytext=(6, 6), fontsize=8)  # fmt: skip
        ax.plot(sc.pos[:, 1], sc.pos[:, 0], lw=1.4, color="tab:blue", label="flown (truth)")
        ax.plot(start[1], start[0], "ko", ms=4, label="start")
        ax.set_aspect("equal")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.grid(alpha=0.3)
        ax.set_title(
            f"{_label(sysid, sc)}\neq. 1 {sc.fitness:.3f} m/s, visited {sc.visited} "
            f"of {len(wps)} (circles {VISIT_RADIUS_M} m = 1 ft)",
            fontsize=9,
        )
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_task_velocity(path: Path, scores: list[tuple[int, TaskScore]]) -> None:
    """The paper's Fig. 4: commanded against flown velocity per axis, each episode a column."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        3, len(scores), figsize=(6 * len(scores), 7), sharex="col", sharey="row", squeeze=False
    )
    for col, (sysid, sc) in enumerate(scores):
        t = sc.t_s - sc.t_s[0]
        for row, name in enumerate(("north", "east", "down")):
            ax = axes[row, col]
            ax.plot(t, sc.target[:, row], color="k", lw=1.4, label="commanded")
            ax.plot(t, sc.vel[:, row], color="tab:blue", lw=1.0, label="flown (truth)")
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(f"v {name} [m/s]")
        axes[0, col].set_title(f"{_label(sysid, sc)}\neq. 2 {sc.fitness:.4f} m²/s²", fontsize=9)
        axes[-1, col].set_xlabel("episode time [s]")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def flock_summary(st: Stacked) -> dict[str, float]:
    """The flock's figures over the whole run (several vehicles)."""
    dmin = fm.min_pairwise_distance(st.pos)
    k = int(np.argmin(dmin))
    pol = fm.polarisation(st.vel, 0.15)
    comps = fm.components_over_time(st.pos[::10], FLOCK_RADIUS_M)
    outside = fm.outside_arena(st.pos, ARENA_RADIUS_M, ARENA_HEIGHT_M).any(axis=1)
    dt = float(np.median(np.diff(st.t_s))) if len(st.t_s) > 1 else 0.0
    return {
        "min_separation_m": float(dmin[k]),
        "min_separation_t_s": float(st.t_s[k]),
        "mean_nearest_neighbor_m": float(fm.nearest_neighbor_distances(st.pos).mean()),
        "polarisation_while_moving": float(np.nanmean(pol)) if np.isfinite(pol).any() else math.nan,
        "max_components": float(comps.max()),
        "collisions": float(len(fm.collision_pairs(st.pos, ROTOR_RADIUS_M))),
        "time_outside_arena_s": float(outside.sum()) * dt,
    }


def plot_distance(path: Path, st: Stacked) -> None:
    """Separation and spacing over time, and the flock's order: polarisation, components."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (dist, order) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    dist.plot(st.t_s, fm.min_pairwise_distance(st.pos), lw=1.2, label="closest pair")
    dist.plot(
        st.t_s, fm.nearest_neighbor_distances(st.pos).mean(axis=1), lw=1.0, label="mean nearest"
    )
    dist.axhline(KEEP_OUT_M, color="tab:orange", ls="--", lw=1, label="keep-out (default)")
    dist.axhline(2 * ROTOR_RADIUS_M, color="tab:red", ls=":", lw=1, label="rotor discs touch")
    dist.set_ylabel("distance [m]")
    dist.set_ylim(bottom=0.0)
    dist.legend(fontsize=7)
    dist.grid(alpha=0.3)
    dist.set_title("distance between vehicles (centre to centre, truth)")
    order.plot(st.t_s, fm.polarisation(st.vel, 0.15), lw=1.0, label="polarisation (moving)")
    step = 10
    order.step(
        st.t_s[::step],
        fm.components_over_time(st.pos[::step], FLOCK_RADIUS_M),
        where="post",
        lw=1.0,
        label=f"components ({FLOCK_RADIUS_M:g} m)",
    )
    order.set_xlabel("sim time [s]")
    order.legend(fontsize=7)
    order.grid(alpha=0.3)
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
        scores = task_scores(runs, record)
        for task, plot in (("waypoint", plot_task_waypoints), ("velocity", plot_task_velocity)):
            mine = [(i, sc) for i, sc in scores if sc.flight.task == task]
            if mine:
                plot(out / f"task_{task}.png", mine)
                plots.append(f"task_{task}.png")
    flock: dict[str, float] = {}
    if len(runs) > 1:
        st = stack(runs)
        if len(st.t_s) > 1:
            flock = flock_summary(st)
            plot_distance(out / "distance.png", st)
            plots.append("distance.png")
    doc = {
        "scenario": name,
        "passed": passed,
        "error": error,
        "wall_s": wall_s,
        "sim_s": sim_s,
        "real_time_factor": sim_s / wall_s if wall_s > 0 else math.nan,
        "criteria": [asdict(v) for v in verdicts],
        "flock": flock,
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
    if flock:
        lines += ["", "| flock (whole run) | value |", "|---|---|"]
        lines += [f"| {name} | {value:.3f} |" for name, value in flock.items()]
    lines += [""] + [f"![{p}]({p})" for p in plots]
    logs = [p for p in ("flight.rrd", "flight.tlog") if (out / p).is_file()]
    if logs:
        lines += ["", "Session log: " + ", ".join(f"[{p}]({p})" for p in logs)]
        lines += ["(`rerun flight.rrd`; the tlog for MAVProxy, QGC, `mavlogdump.py`)"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return passed
