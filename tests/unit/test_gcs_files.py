"""Mission and parameter files: real-world examples, round trips, malformed input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from gcs.files import (
    FileFormatError,
    Mission,
    MissionItem,
    ParamFile,
    load_mission,
    load_params,
    mission_from_items,
    save_mission,
    save_params,
)
from gcs.files.params_file import diff_params, format_params, parse_params
from gcs.files.plan import format_plan, parse_plan
from gcs.files.waypoints import format_waypoints, parse_waypoints

pytestmark = pytest.mark.unit

DATA = Path(__file__).resolve().parents[1] / "data" / "gcs"


def _same_items(a: list[MissionItem], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b, strict=True))


def test_qgc_plan_example_reads_every_item() -> None:
    m = load_mission(DATA / "square.plan")
    assert [it.command for it in m.items] == [22, 16, 16, 178, 16, 20]
    assert m.items[0].frame == 3 and math.isnan(m.items[0].params[3])
    assert m.items[2].params[:4] == (2.0, 0.3, 0.0, 90.0)
    assert m.items[2].params[4:] == pytest.approx((47.39776898, 8.54563373, 2.0))
    assert m.home == pytest.approx((47.397742, 8.545594, 488.0))
    assert m.cruise_speed_mps == 1.5 and not m.home_in_items


def test_wpl_example_keeps_home_at_seq0() -> None:
    m = load_mission(DATA / "square.waypoints")
    assert m.home_in_items
    assert [it.command for it in m.items] == [16, 22, 16, 19, 16, 177, 21]
    assert m.items[0].current and m.home == pytest.approx((47.397742, 8.545594, 488.0))
    assert m.items[5].params[:2] == (2.0, 1.0)  # DO_JUMP to 2, repeat once


@pytest.mark.parametrize("name", ["square.plan", "square.waypoints"])
def test_mission_round_trip_both_formats(name: str, tmp_path: Path) -> None:
    original = load_mission(DATA / name)
    for suffix in (".plan", ".waypoints"):
        path = tmp_path / f"out{suffix}"
        save_mission(original, path)
        back = load_mission(path)
        # Converting between the formats moves the home between plannedHomePosition and seq 0.
        items = original.items
        if original.home_in_items and not back.home_in_items:
            items = items[1:]
        if not original.home_in_items and back.home_in_items:
            back_items = back.items[1:]
        else:
            back_items = back.items
        assert _same_items(items, back_items), suffix
        assert back.home == pytest.approx(original.home)


def test_plan_written_is_what_qgc_reads() -> None:
    doc = json.loads(format_plan(load_mission(DATA / "square.plan")))
    assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2
    item = doc["mission"]["items"][0]
    assert item["type"] == "SimpleItem" and len(item["params"]) == 7 and item["params"][3] is None


def test_plan_complex_item_refused_by_name() -> None:
    doc = json.loads((DATA / "square.plan").read_text())
    doc["mission"]["items"].insert(2, {"type": "ComplexItem", "complexItemType": "survey"})
    with pytest.raises(FileFormatError, match=r"mission\.items\[2\].*survey.*not supported"):
        parse_plan(json.dumps(doc), "x.plan")


@pytest.mark.parametrize(
    ("mutate", "where"),
    [
        (
            lambda d: d["mission"]["items"][1].__setitem__("params", [0, 0, 0]),
            r"items\[1\]\.params",
        ),
        (
            lambda d: d["mission"]["items"][3]["params"].__setitem__(2, "fast"),
            r"items\[3\]\.params\[2\]",
        ),
        (lambda d: d["mission"]["items"][0].__setitem__("command", 99999), r"items\[0\].*MAV_CMD"),
        (lambda d: d["mission"]["items"][0].__setitem__("frame", 1.5), r"items\[0\]\.frame"),
        (lambda d: d.__setitem__("fileType", "Fence"), "fileType"),
        (lambda d: d["mission"].__setitem__("version", 1), r"mission\.version"),
    ],
)
def test_plan_malformed_names_the_field(mutate, where: str) -> None:
    doc = json.loads((DATA / "square.plan").read_text())
    mutate(doc)
    with pytest.raises(FileFormatError, match=where):
        parse_plan(json.dumps(doc), "x.plan")


def test_plan_bad_json_names_the_line() -> None:
    lines = (DATA / "square.plan").read_text().splitlines()
    broken = next(i for i, line in enumerate(lines) if '"command": 178,' in line)
    lines[broken] = lines[broken].rstrip(",")  # the missing comma is noticed on the next line
    with pytest.raises(FileFormatError, match=rf"line {broken + 2} column"):
        parse_plan("\n".join(lines), "x.plan")


@pytest.mark.parametrize(
    ("line_no", "replacement", "match"),
    [
        (3, "2\t0\t3\t16\t1\t0.3\t0\t0\t47.3\t8.5\t1.5", "line 3: expected 12 fields, got 11"),
        (4, "2\t0\t3\t19\t5\t0\t0\t0\tnorth\t8.5\t2\t1", "line 4: parameter"),
        (5, "7\t0\t3\t16\t0\t0.3\t0\t0\t47.3\t8.5\t2\t1", r"line 5: seq 7 out of order"),
        (6, "4\t0\t2\t177\t2\t1\t0\t0\t0\t0\t0\tyes", "line 6: autocontinue"),
        (2, "0\t0\t3\t65000\t0\t0\t0\t0\t47.3\t8.5\t1.5\t1", "line 2: unknown MAV_CMD"),
    ],
)
def test_wpl_malformed_names_the_line(line_no: int, replacement: str, match: str) -> None:
    lines = (DATA / "square.waypoints").read_text().splitlines()
    lines[line_no - 1] = replacement
    with pytest.raises(FileFormatError, match=match):
        parse_waypoints("\n".join(lines), "x.waypoints")


def test_wpl_header_required() -> None:
    with pytest.raises(FileFormatError, match="line 1"):
        parse_waypoints("QGC WPL 100\n", "x")


def test_wpl_format_builds_home_from_plan_home() -> None:
    m = Mission(items=[MissionItem(16, 1, (0, 0, 0, 0, 1.0, 2.0, -1.5))], home=(47.0, 8.0, 400.0))
    text = format_waypoints(m)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110" and lines[1].split("\t")[8:11] == [
        "47.000000",
        "8.000000",
        "400.000000",
    ]
    back = parse_waypoints(text)
    assert back.items[1].same_as(m.items[0])


def test_mission_item_int_fields_by_frame() -> None:
    glob = MissionItem(16, 3, (0, 0, 0, math.nan, 47.3977420, 8.5455940, 1.5))
    assert glob.to_int_fields() == (473977420, 85455940, 1.5)
    local = MissionItem(16, 1, (0, 0, 0, 0, 1.25, -2.5, -1.5))
    assert local.to_int_fields() == (12500, -25000, -1.5)
    back = MissionItem.from_int_fields(16, 1, (0, 0, 0, 0), 12500, -25000, -1.5)
    assert back.same_as(local)


def test_params_mavproxy_example_and_round_trip(tmp_path: Path) -> None:
    pf = load_params(DATA / "tuning.parm")
    assert pf.fmt == "mavproxy" and pf.values == {
        "MPC_XY_VEL_MAX": 1.5,
        "MPC_Z_VEL_MAX_UP": 0.8,
        "COM_OF_LOSS_T": 1.0,
    }
    save_params(pf, tmp_path / "p.parm")
    assert load_params(tmp_path / "p.parm").values == pf.values


def test_params_qgc_example_and_round_trip(tmp_path: Path) -> None:
    pf = load_params(DATA / "tuning.params")
    assert pf.fmt == "qgc" and (pf.sysid, pf.compid) == (1, 1)
    assert pf.values["MPC_Z_VEL_MAX_UP"] == pytest.approx(0.8, rel=1e-7)
    save_params(pf, tmp_path / "p.params")
    again = load_params(tmp_path / "p.params")
    assert again.values == pf.values and again.fmt == "qgc"
    # The two example files hold the same parameters (float32 rounding aside).
    assert diff_params(load_params(DATA / "tuning.parm").values, pf.values) == []


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("A 1\nB\n", "line 2: expected 'NAME value'"),
        ("A 1\nB two\n", "line 2: value 'two' is not a number"),
        ("A 1\nA 2\n", "line 2: parameter A given twice"),
        ("THIS_NAME_IS_TOO_LONG 1\n", "line 1: bad parameter name"),
        ("A nan\n", "line 1: value 'nan' is not finite"),
        ("# c\n1\t1\tA\t1\t9\n1\t1\tB\t2\n", "line 3: expected 5 tab-separated"),
        ("1\t1\tA\t1\t9\n2\t1\tB\t2\t9\n", "line 2: component 2/1 differs"),
        ("1\t1\tA\t1\t42\n", "line 1: unknown MAV_PARAM_TYPE"),
    ],
)
def test_params_malformed_names_the_line(text: str, match: str) -> None:
    with pytest.raises(FileFormatError, match=match):
        parse_params(text, "p")


def test_params_diff_reports_changed_and_missing() -> None:
    rows = diff_params({"A": 1.0, "B": 2.0, "C": 3.0}, {"A": 1.0, "B": 2.5, "D": 4.0})
    assert rows == [("B", 2.0, 2.5), ("C", 3.0, None), ("D", None, 4.0)]


def test_format_params_rejects_unknown_format() -> None:
    with pytest.raises(ValueError, match="format"):
        format_params(ParamFile({"A": 1.0}, fmt="ini"))


def test_downloaded_home_item_becomes_the_home(tmp_path: Path) -> None:
    wpl = load_mission(DATA / "square.waypoints")
    down = mission_from_items(wpl.items)  # what the vehicle gives back after a WPL upload
    assert down.home_in_items and down.home == pytest.approx((47.397742, 8.545594, 488.0))
    save_mission(down, tmp_path / "d.plan")
    plan = load_mission(tmp_path / "d.plan")
    assert plan.home == pytest.approx(down.home) and len(plan.items) == len(wpl.items) - 1
    px4_style = mission_from_items(load_mission(DATA / "square.plan").items)
    assert not px4_style.home_in_items and px4_style.home is None
