"""A recording as a person opening it sees it: the blueprint stored in the .rrd read back (views
present, the arena the largest, a tab per vehicle), and the viewer itself rendering it to a PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dialect
from dialect import mavlink
from flightcore.geodesy import GeodeticOrigin
from gcs.links import pack_message
from gcs.modes import custom_mode_from_name
from gcs.rerun_blueprint import VEHICLE_PLOTS, flight_blueprint, read_layout
from gcs.rerun_screenshot import missing_tools, screenshot
from gcs.scripted_peer import telemetry_messages, truth_message
from gcs.telemetry_log import SessionRecorder, open_recording

pytestmark = pytest.mark.contract

ORIGIN = GeodeticOrigin(47.3977420, 8.5455940, 488.0)


def _flock_messages(n_vehicles: int, seconds: float) -> list[Any]:
    rx = dialect.codec(0, 0)
    out: list[Any] = []
    for sysid in range(1, n_vehicles + 1):
        veh = dialect.codec(sysid, 1)
        board = dialect.codec(sysid, mavlink.MAV_COMP_ID_PERIPHERAL)
        armed = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        hb = veh.heartbeat_encode(
            mavlink.MAV_TYPE_COAXIAL, 0, armed, custom_mode_from_name("MISSION"), 4
        )
        out += rx.parse_buffer(pack_message(veh, hb)) or []
        origin = veh.gps_global_origin_encode(473977420, 85455940, 488000, 0)
        out += rx.parse_buffer(pack_message(veh, origin)) or []
        for tick in range(int(seconds * 20)):
            t_s = 10.0 + 0.05 * tick
            for m in telemetry_messages(veh, t_s, sysid, tick):
                out += rx.parse_buffer(pack_message(veh, m)) or []
            truth = truth_message(board, t_s, sysid, ORIGIN)
            out += rx.parse_buffer(pack_message(board, truth)) or []
    return out


def _recording(tmp_path: Path, n_vehicles: int, seconds: float) -> Path:
    rrd = tmp_path / "flight.rrd"
    with SessionRecorder(None, rrd) as rec:
        for m in _flock_messages(n_vehicles, seconds):
            rec.record(m)
    return rrd


def _check_layout(rrd: Path, sysids: list[int]) -> dict[str, float]:
    root = read_layout(rrd)
    areas = root.areas()
    by_name = {v.name: a for v, a in areas}
    arena = [v for v, _ in areas if v.view_class == "3D"]
    assert len(arena) == 1 and arena[0].origin == "world" and arena[0].contents == ["$origin/**"]
    events = [v for v, _ in areas if v.view_class == "TextLog"]
    assert len(events) == 1 and events[0].origin == "events"
    # The arena is the largest view by far.
    largest = max(a for v, a in areas if v.view_class != "3D")
    assert by_name["arena"] > 2.5 * largest
    tabs = [c for c in root.children if c.kind == "tabs"]
    assert len(tabs) == 1
    assert [t.name for t in tabs[0].children] == [f"vehicle {i}" for i in sysids]
    for sysid, tab in zip(sysids, tabs[0].children, strict=True):
        views = tab.views()
        assert [v.name for v in views] == [name for name, _ in VEHICLE_PLOTS]
        assert all(v.view_class == "TimeSeries" and v.origin == f"plots/{sysid}" for v in views)
        assert views[1].contents == ["$origin/velocity", "$origin/velocity_cmd"]
    return by_name


def test_every_recording_carries_the_flight_layout(tmp_path: Path) -> None:
    rrd = _recording(tmp_path, 3, 1.0)
    _check_layout(rrd, [1, 2, 3])


def test_fifty_vehicles_are_fifty_tabs_with_the_same_plot_sizes(tmp_path: Path) -> None:
    few, many = tmp_path / "3.rrd", tmp_path / "50.rrd"
    for path, n in ((few, 3), (many, 50)):
        rec = open_recording(path, "r")
        rec.send_blueprint(flight_blueprint(range(1, n + 1)))
        rec.flush(timeout_sec=10.0)
        rec.disconnect()
    assert _check_layout(many, list(range(1, 51))) == pytest.approx(_check_layout(few, [1, 2, 3]))


def test_a_recording_without_a_blueprint_is_named(tmp_path: Path) -> None:
    rec = open_recording(tmp_path / "bare.rrd", "r")
    rec.flush(timeout_sec=10.0)
    rec.disconnect()
    with pytest.raises(ValueError, match="no blueprint"):
        read_layout(tmp_path / "bare.rrd")


@pytest.mark.skipif(bool(missing_tools()), reason=missing_tools() or "tools present")
def test_the_viewer_renders_the_arena_and_the_plots(tmp_path: Path) -> None:
    from PIL import Image

    rrd = _recording(tmp_path, 3, 2.0)
    png = screenshot(rrd, tmp_path / "flight.png", width_px=1600, height_px=1000)
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape == (1000, 1600, 3)
    root = read_layout(rrd)
    arena_w = root.shares[0] / sum(root.shares)
    # The arena view (left column, upper part): its grey outline and the vehicles are drawn.
    arena = img[120:560, 20 : int(1600 * arena_w) - 20]
    outline = (np.abs(arena - arena.mean(axis=2, keepdims=True)).max(axis=2) < 12) & (
        arena.mean(axis=2) > 70
    )
    assert outline.mean() > 0.002, "no arena outline in the 3D view"
    # The vehicle tab (right column): attitude and velocity plotted in their NED colours.
    plots = img[120:700, int(1600 * arena_w) + 20 :]
    red = (plots[..., 0] > 180) & (plots[..., 1] < 110) & (plots[..., 2] < 110)
    assert red.sum() > 50, "no series drawn in the vehicle's plots"
