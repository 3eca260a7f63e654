"""`ultraswarm gcs` one-shot commands fly three SITL helicopters end to end: take-off, a
velocity segment in OFFBOARD, a mission file on one vehicle, landing. Judged on the vehicles'
own (sim) time and positions, watched by a second GCS on SITL's second GCS port."""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.fleet import Fleet
from ultraswarm.sitl_process import running_sitl

pytestmark = pytest.mark.sitl

DATA = Path(__file__).resolve().parents[1] / "data" / "gcs"
WALL_GUARD_S = 60.0


def _gcs(port: int, tmp_path: Path, *words: str) -> str:
    out = io.StringIO()
    argv = [
        "-c",
        f"udpin:127.0.0.1:{port}",
        "--vehicles",
        "3",
        "--discover-timeout",
        "20",
        "--log-dir",
        str(tmp_path / "gcs"),
        *words,
    ]
    rc = main(argv, out=out)
    text = out.getvalue()
    assert rc == 0, f"{words}: exit {rc}\n{text}"
    return text


def _sim_wait(watch: Fleet, predicate, sim_s: float, what: str) -> None:
    """Until predicate holds for vehicles 1-3, within sim_s of vehicle time (wall guard)."""
    t0 = {i: watch.state(i).vehicle_time_s or 0.0 for i in (1, 2, 3)}
    results = watch.wait_until(
        [1, 2, 3],
        lambda st: predicate(st) or (st.vehicle_time_s or 0.0) - t0[st.sysid] > sim_s,
        WALL_GUARD_S,
    )
    states = {i: watch.state(i) for i in (1, 2, 3)}
    assert all(r.ok for r in results.values()), what
    assert all(predicate(st) for st in states.values()), (
        what,
        {i: (st.mode_name, st.pos_ned_m) for i, st in states.items()},
    )


def test_cli_flies_three_helicopters(tmp_path: Path) -> None:
    with running_sitl(tmp_path, scenario="three", speed="1") as sitl:
        watch = Fleet([f"udpin:127.0.0.1:{sitl.mavsdk_port}"], sysid=247).start()
        try:
            assert watch.wait_for_vehicles(3, 30.0) == [1, 2, 3]
            _sim_wait(watch, lambda s: s.estimator_health == "OK", 10.0, "estimators aligned")
            start = {i: watch.state(i).pos_ned_m for i in (1, 2, 3)}

            text = _gcs(sitl.gcs_port, tmp_path, "arm")
            assert text.count("ACCEPTED") == 3
            _gcs(sitl.gcs_port, tmp_path, "takeoff", "1.2")
            _sim_wait(
                watch,
                lambda s: s.pos_ned_m is not None and -s.pos_ned_m[2] > 1.0,
                15.0,
                "take-off to 1.2 m",
            )
            _sim_wait(watch, lambda s: s.mode_name == "HOLD", 10.0, "take-off done")
            before = {i: watch.state(i).pos_ned_m for i in (1, 2, 3)}

            # 0.3 m/s north for 3 s (wall; the vehicles run at about real time) in OFFBOARD.
            t_sim0 = watch.state(1).vehicle_time_s or 0.0
            text = _gcs(
                sitl.gcs_port,
                tmp_path,
                "velocity",
                "0.3",
                "0",
                "0",
                "--duration",
                "3",
                "--mode",
                "OFFBOARD",
            )
            assert text.count("FOLLOWING") == 3, text
            streamed_s = (watch.state(1).vehicle_time_s or 0.0) - t_sim0
            _gcs(sitl.gcs_port, tmp_path, "mode", "HOLD")
            _sim_wait(
                watch,
                lambda s: s.vel_ned_mps is not None and math.dist(s.vel_ned_mps, (0, 0, 0)) < 0.1,
                10.0,
                "stopped",
            )
            for i in (1, 2, 3):
                moved_n = watch.state(i).pos_ned_m[0] - before[i][0]
                # 0.3 m/s for the streamed sim time, less the speed-up, plus the braking.
                assert 0.3 * streamed_s * 0.5 < moved_n < 0.3 * streamed_s * 1.5, (i, moved_n)
                assert abs(watch.state(i).pos_ned_m[1] - before[i][1]) < 0.3

            # The mission file, on vehicle 2 only (it flies the east = 0 line).
            _gcs(
                sitl.gcs_port,
                tmp_path,
                "-t",
                "2",
                "mission",
                "upload",
                str(DATA / "arena_local.plan"),
            )
            _gcs(sitl.gcs_port, tmp_path, "-t", "2", "mission", "start")
            _gcs(sitl.gcs_port, tmp_path, "-t", "2", "wait", "mission-complete", "--timeout", "60")
            reached = watch.state(2).pos_ned_m
            assert math.dist(reached, (0.0, 0.0, -1.5)) < 0.35, reached

            _gcs(sitl.gcs_port, tmp_path, "land")
            _gcs(sitl.gcs_port, tmp_path, "wait", "disarmed", "--timeout", "40")
            for i in (1, 3):  # landed where they were after the velocity segment
                assert math.dist(watch.state(i).pos_ned_m[:2], start[i][:2]) < 1.5
        finally:
            watch.close()
    events = (sitl.log_dir / "events.jsonl").read_text()
    assert '"crash"' not in events, events
