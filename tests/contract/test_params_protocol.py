"""The parameter protocol: list, read by name and index, set, refusals, persistence."""

from __future__ import annotations

import math

import pytest

from dialect import mavlink
from tests.contract.harness import make_vehicle

pytestmark = [pytest.mark.contract, pytest.mark.quick_vehicle]


def name(msg) -> str:
    return msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()


def test_list_has_every_parameter_once_with_count_and_index(vehicle, gcs) -> None:
    gcs.send(gcs.mav.param_request_list_encode(1, 1))
    values = gcs.take("PARAM_VALUE")
    n = len(vehicle.params)
    assert n > 20 and len(values) == n
    assert {v.param_count for v in values} == {n}
    assert sorted(v.param_index for v in values) == list(range(n))
    assert {v.param_type for v in values} == {mavlink.MAV_PARAM_TYPE_REAL32}
    for v in values:
        assert vehicle.params.name_at(v.param_index) == name(v)
        assert v.param_value == pytest.approx(vehicle.params[name(v)], rel=1e-6)


def test_read_by_name_and_by_index(vehicle, gcs) -> None:
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1))
    (v,) = gcs.take("PARAM_VALUE")
    assert name(v) == "MIS_TAKEOFF_ALT" and v.param_value == pytest.approx(1.0)
    assert v.param_index == vehicle.params.index("MIS_TAKEOFF_ALT")
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"", 3))
    (v,) = gcs.take("PARAM_VALUE")
    assert v.param_index == 3 and name(v) == vehicle.params.name_at(3)
    # A 16-character name has no terminator on the wire.
    long_names = [p for p in vehicle.params if len(p) == 16]
    if long_names:
        gcs.send(gcs.mav.param_request_read_encode(1, 1, long_names[0].encode(), -1))
        assert name(gcs.take("PARAM_VALUE")[0]) == long_names[0]
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1))
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"", 10_000))
    assert gcs.take("PARAM_VALUE") == []
    assert len(gcs.take("STATUSTEXT")) == 2


def test_set_answers_persists_and_survives_restart(world, gcs, tmp_path) -> None:
    gcs.send(gcs.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 2.5, mavlink.MAV_PARAM_TYPE_REAL32))
    (v,) = gcs.take("PARAM_VALUE")
    assert name(v) == "MIS_TAKEOFF_ALT" and v.param_value == pytest.approx(2.5)
    assert world.vehicle.params["MIS_TAKEOFF_ALT"] == pytest.approx(2.5)
    path = tmp_path / "vehicle.params"
    assert "MIS_TAKEOFF_ALT" in path.read_text()
    again = make_vehicle(params_path=path)
    assert again.params["MIS_TAKEOFF_ALT"] == pytest.approx(2.5)


@pytest.mark.parametrize("bad", [99.0, -1.0, math.nan, math.inf])
def test_out_of_range_is_refused_by_echoing_the_old_value(vehicle, gcs, bad, tmp_path) -> None:
    before = vehicle.params["MIS_TAKEOFF_ALT"]
    revision = vehicle.params.revision
    gcs.send(gcs.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", bad, mavlink.MAV_PARAM_TYPE_REAL32))
    (v,) = gcs.take("PARAM_VALUE")
    assert v.param_value == pytest.approx(before)
    assert vehicle.params["MIS_TAKEOFF_ALT"] == before and vehicle.params.revision == revision
    assert any("MIS_TAKEOFF_ALT" in m.text for m in gcs.take("STATUSTEXT"))
    assert not (tmp_path / "vehicle.params").exists()  # nothing changed, nothing written


def test_unknown_name_and_other_targets(vehicle, gcs) -> None:
    gcs.send(gcs.mav.param_set_encode(1, 1, b"NOPE", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert gcs.take("PARAM_VALUE") == [] and gcs.take("STATUSTEXT")
    gcs.send(gcs.mav.param_set_encode(9, 1, b"MIS_TAKEOFF_ALT", 2.0, 9))
    gcs.send(gcs.mav.param_request_list_encode(9, 0))
    assert gcs.take("PARAM_VALUE") == []
    assert vehicle.params["MIS_TAKEOFF_ALT"] == pytest.approx(1.0)


def test_broken_params_file_is_a_clear_error(tmp_path) -> None:
    path = tmp_path / "bad.params"
    path.write_text("MIS_TAKEOFF_ALT 99\n")
    with pytest.raises(ValueError, match=r"bad\.params:1"):
        make_vehicle(params_path=path)


def test_battery_thresholds_that_cross_give_unknown_not_a_crash(world, gcs) -> None:
    for name, value in ((b"BAT_V_EMPTY", 3.9), (b"BAT_V_CHARGED", 3.9)):
        gcs.send(gcs.mav.param_set_encode(1, 1, name, value, mavlink.MAV_PARAM_TYPE_REAL32))
    world.run_s(1.0)
    assert gcs.take("SYS_STATUS")[-1].battery_remaining == -1
    gcs.send(gcs.mav.param_set_encode(1, 1, b"BAT_V_EMPTY", 3.5, mavlink.MAV_PARAM_TYPE_REAL32))
    world.run_s(1.0)
    # 11.8 V over 3 cells = 3.93 V per cell, between 3.5 V empty and 3.9 V full: full.
    assert gcs.take("SYS_STATUS")[-1].battery_remaining == 100


def _flock_params(gcs, **changes: float):
    """A US_FLOCK_PARAMS with the defaults but `changes`, to vehicle 1."""
    values = {
        "separation_weight": 1.0,
        "alignment_weight": 0.3,
        "cohesion_weight": 0.3,
        "offset_weight": 0.8,
        "separation_radius": 1.8,
        "neighbor_radius": 3.0,
        "max_speed": 0.6,
        "stale_timeout": 1.0,
        **changes,
    }
    return gcs.mav.us_flock_params_encode(*values.values(), 1, 1)


def test_flock_params_message_is_the_registry_written_all_or_none(world, gcs) -> None:
    reg = world.vehicle.params
    gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_US_FLOCK_PARAMS)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_ACCEPTED
    (now,) = gcs.take("US_FLOCK_PARAMS")
    assert (now.separation_radius, now.stale_timeout) == pytest.approx((1.8, 1.0))
    gcs.send(_flock_params(gcs, separation_radius=2.2, max_speed=0.5, stale_timeout=1.5))
    (ans,) = gcs.take("US_FLOCK_PARAMS")
    assert (ans.separation_radius, ans.max_speed) == pytest.approx((2.2, 0.5))
    assert (reg["FLK_SEP_RAD"], reg["FLK_SPEED_MAX"]) == pytest.approx((2.2, 0.5))
    assert reg["SEP_STALE_T"] == pytest.approx(1.5)  # stale_timeout is separation's
    before = {n: reg[n] for n in reg}
    refusals = [
        (_flock_params(gcs, cohesion_weight=-1.0), "FLK_W_COH=-1 refused"),
        (_flock_params(gcs, alignment_weight=math.nan), "alignment_weight NaN refused"),
        (_flock_params(gcs, separation_radius=0.7), "below the keep-out"),
        (_flock_params(gcs, neighbor_radius=1.5), "not beyond the separation radius"),
    ]
    for msg, words in refusals:
        gcs.send(msg)
        (ans,) = gcs.take("US_FLOCK_PARAMS")  # the values it holds, unchanged
        assert ans.separation_radius == pytest.approx(2.2)
        assert any(words in t for t in gcs.texts()), words
        assert {n: reg[n] for n in reg} == before  # nothing changed
    other = gcs.mav.us_flock_params_encode(9, 9, 9, 9, 9, 9, 2, 9, 2, 1)
    gcs.send(other)  # for vehicle 2: not ours
    assert gcs.take("US_FLOCK_PARAMS") == [] and reg["FLK_W_SEP"] == pytest.approx(1.0)
