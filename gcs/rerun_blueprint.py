"""The layout every flight recording opens with (live, converted from a tlog, regression runs,
the demo): the arena in 3D as the main view, the event log under it beside the timeline, and one
tab per vehicle holding its time series grouped as a pilot reads them.

    +------------------------------+-------------------------------+
    |                              | [vehicle 1] [vehicle 2] ...   |
    |   arena 3D (world/**)        |  attitude+rates | velocity    |
    |                              |  position error | est - truth |
    |                              |  estimator      | battery     |
    +------------------------------+  actuators                    |
    |   events (events/**)         |                               |
    +------------------------------+-------------------------------+

Tabs keep 50 vehicles as usable as 3: one vehicle's seven plots at a time, never a grid of
hundreds. The 3D view shows everything under `world/`, so entities added there later (the flock's
neighbour graph, separation spheres, reference point) appear in it without a layout change.
Entity paths are those of `gcs.rerun_telemetry` (its docstring lists them).
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rerun.blueprint as rrb

TIMELINE = "sim_time"  # the vehicles' own clock (sim time in SITL), gcs.rerun_telemetry's index

# The arena's share of the window's width and of its column's height: the largest view.
ARENA_COLUMN_SHARE = 1.0
VEHICLE_COLUMN_SHARE = 1.0
ARENA_ROW_SHARE = 3.0
EVENTS_ROW_SHARE = 1.0

# (view name, entities under plots/<id>/), in the order a pilot reads them.
VEHICLE_PLOTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("attitude and rates", ("attitude", "rates")),
    ("velocity: commanded vs flown", ("velocity", "velocity_cmd")),
    ("position error (setpoint - estimate)", ("position_error",)),
    ("estimate - truth (SITL)", ("truth_error/position", "truth_error/attitude")),
    ("estimator test ratios", ("estimator",)),
    ("battery", ("battery",)),
    ("actuators", ("actuators",)),
)


def vehicle_tab(sysid: int) -> rrb.Grid:
    """One vehicle's time series, two columns of views."""
    origin = f"plots/{sysid}"
    views = [
        rrb.TimeSeriesView(
            name=name,
            origin=origin,
            contents=[f"$origin/{entity}" for entity in entities],
            plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop),
        )
        for name, entities in VEHICLE_PLOTS
    ]
    return rrb.Grid(*views, grid_columns=2, name=f"vehicle {sysid}")


def flight_blueprint(sysids: Iterable[int]) -> rrb.Blueprint:
    arena = rrb.Spatial3DView(name="arena", origin="world")
    events = rrb.TextLogView(name="events", origin="events")
    left = rrb.Vertical(arena, events, row_shares=[ARENA_ROW_SHARE, EVENTS_ROW_SHARE])
    tabs = [vehicle_tab(i) for i in sorted(set(sysids))]
    root: rrb.Container = left
    if tabs:
        root = rrb.Horizontal(
            left,
            rrb.Tabs(*tabs, active_tab=0),
            column_shares=[ARENA_COLUMN_SHARE, VEHICLE_COLUMN_SHARE],
        )
    return rrb.Blueprint(
        root,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # The timeline bar stays in view, following the newest data (live or at a file's end).
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="following"),
        auto_layout=False,
        auto_views=False,
    )


# ---- reading a recording's layout back (what the viewer will open with) -------------------------
_CONTAINER_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


@dataclass
class LayoutNode:
    """A container (kind tabs / horizontal / vertical / grid, with children) or a view (kind
    'view', with view_class such as '3D', 'TimeSeries', 'TextLog', and its origin)."""

    kind: str
    name: str = ""
    view_class: str = ""
    origin: str = ""
    contents: list[str] = field(default_factory=list)
    shares: list[float] = field(default_factory=list)
    grid_columns: int | None = None
    children: list[LayoutNode] = field(default_factory=list)

    def views(self) -> list[LayoutNode]:
        if self.kind == "view":
            return [self]
        return [v for c in self.children for v in c.views()]

    def areas(self, area: float = 1.0) -> list[tuple[LayoutNode, float]]:
        """Each view with its share of the window when shown (a tab's views as if selected)."""
        if self.kind == "view":
            return [(self, area)]
        n = len(self.children)
        if self.kind == "tabs":
            parts = [area] * n
        elif self.kind == "grid":
            cols = self.grid_columns or max(1, math.ceil(math.sqrt(n)))
            rows = max(1, math.ceil(n / cols))
            parts = [area / (cols * rows)] * n
        else:
            shares = self.shares if len(self.shares) == n else [1.0] * n
            parts = [area * s / sum(shares) for s in shares]
        return [
            pair for child, a in zip(self.children, parts, strict=True) for pair in child.areas(a)
        ]


def _cell(row: dict[str, list[Any]], column: str) -> list[Any]:
    """One component's latest value as the list rerun stores it (mono components hold one)."""
    values = row.get(column)
    return list(values[0] or []) if values else []


def _one(row: dict[str, list[Any]], column: str) -> Any:
    cell = _cell(row, column)
    return cell[0] if cell else None


def read_layout(rrd_path: str | Path) -> LayoutNode:
    """The root container of the last blueprint stored in an .rrd. ValueError when it has none."""
    from rerun.chunk import RrdReader

    reader = RrdReader(Path(rrd_path))
    stores = reader.blueprints()
    if not stores:
        raise ValueError(f"{rrd_path}: no blueprint in the recording")
    rows: dict[str, dict[str, list[Any]]] = {}
    for chunk in reader.stream(store=stores[-1]):
        batch = chunk.to_record_batch()
        row = rows.setdefault(chunk.entity_path.lstrip("/"), {})
        for name, column in zip(batch.schema.names, batch.columns, strict=True):
            values = column.to_pylist()
            if values:
                row[name] = values[-1:]  # the latest write wins
    root_id = _one(rows.get("viewport", {}), "ViewportBlueprint:root_container")
    if root_id is None:
        raise ValueError(f"{rrd_path}: the blueprint has no root container")

    def node(path: str) -> LayoutNode:
        row = rows.get(path, {})
        if path.startswith("view/"):
            query = rows.get(f"{path}/ViewContents", {})
            return LayoutNode(
                "view",
                name=_one(row, "ViewBlueprint:display_name") or "",
                view_class=_one(row, "ViewBlueprint:class_identifier") or "",
                origin=_one(row, "ViewBlueprint:space_origin") or "",
                contents=list(_cell(query, "ViewContents:query")),
            )
        kind = _CONTAINER_KINDS.get(_one(row, "ContainerBlueprint:container_kind"), "?")
        axis = "col" if kind == "horizontal" else "row"
        shares = _cell(row, f"ContainerBlueprint:{axis}_shares")
        return LayoutNode(
            kind,
            name=_one(row, "ContainerBlueprint:display_name") or "",
            shares=shares,
            grid_columns=_one(row, "ContainerBlueprint:grid_columns"),
            children=[node(c) for c in _cell(row, "ContainerBlueprint:contents")],
        )

    return node(f"container/{uuid.UUID(bytes=bytes(root_id))}")
