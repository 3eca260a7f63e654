"""Session logging: the tlog pymavlink reads back, the .rrd rerun reads back, the converter's
recording equal to the live one, and at most about a second lost when the GCS is killed."""

from __future__ import annotations

import io
import math
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest

import dialect
from dialect import mavlink, mavutil_connection
from flightcore.geodesy import GeodeticOrigin
from gcs.cli import main
from gcs.convert import convert_tlog
from gcs.fleet import Fleet
from gcs.links import pack_message
from gcs.modes import custom_mode_from_name
from gcs.rrd_files import left_open, open_marker, verify
from gcs.scripted_peer import TRUTH_OFFSET_NED_M, ScriptedPeer, telemetry_messages, truth_message
from gcs.telemetry_log import SessionRecorder, tlog_record

pytestmark = pytest.mark.contract

T0_WALL_S = 1_765_000_000.0
ORIGIN = (473977420, 85455940, 488000)
ORIGIN_GEO = GeodeticOrigin(47.3977420, 8.5455940, 488.0)


def _flight_messages() -> list[Any]:
    """What one vehicle (sysid 1) says over 2 s of sim time from t = 10 s, plus a mission upload
    by the GCS (sysid 246), as parsed message objects."""
    veh, gcs, rx = dialect.codec(1, 1), dialect.codec(246, 191), dialect.codec(0, 0)
    board = dialect.codec(1, mavlink.MAV_COMP_ID_PERIPHERAL)  # the SITL world's truth
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    out: list[Any] = []

    def add(codec: Any, msg: Any) -> None:
        out.extend(rx.parse_buffer(pack_message(codec, msg)) or [])

    add(
        veh,
        veh.heartbeat_encode(mavlink.MAV_TYPE_COAXIAL, 0, base, custom_mode_from_name("HOLD"), 3),
    )
    add(veh, veh.gps_global_origin_encode(*ORIGIN, 0))
    add(gcs, gcs.mission_count_encode(1, 1, 2, 0))
    for seq, (lat, lon) in enumerate([(473977690, 85455940), (473977690, 85456337)]):
        add(
            gcs,
            gcs.mission_item_int_encode(
                1, 1, seq, 3, 16, 0, 1, 0, 0, 0, math.nan, lat, lon, 2.0, 0
            ),
        )
    for tick in range(41):
        t_s = 10.0 + 0.05 * tick
        for m in telemetry_messages(veh, t_s, 1, tick):
            add(veh, m)
        add(board, truth_message(board, t_s, 1, ORIGIN_GEO))
        if tick == 20:
            armed = base | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            add(
                veh,
                veh.heartbeat_encode(
                    mavlink.MAV_TYPE_COAXIAL, 0, armed, custom_mode_from_name("MISSION"), 4
                ),
            )
            add(veh, veh.statustext_encode(mavlink.MAV_SEVERITY_WARNING, b"Battery low"))
    return out


def _record(messages: list[Any], tlog: Path, rrd: Path | None) -> None:
    clock = iter(T0_WALL_S + 0.001 * i for i in range(10**6))
    with SessionRecorder(tlog, rrd, wall_clock_s=lambda: next(clock), recording_id="r") as rec:
        for m in messages:
            rec.record(m, outgoing=m.get_srcSystem() == 246)
    assert rec.dropped == 0 and rec.errors == []


def _read_rrd(paths: dict[str, Path]) -> dict[str, Any]:
    import rerun as rr

    with rr.server.Server(
        host="127.0.0.1", datasets={k: [str(p)] for k, p in paths.items()}
    ) as srv:
        client = srv.client()
        frames = {}
        for name in paths:
            dataset = client.get_dataset(name)  # keep each object alive while its query runs
            reader = dataset.reader(index="sim_time")
            frames[name] = reader.to_pandas()
        return frames


def _content(df: Any) -> dict[str, list[tuple[float, str]]]:
    """Per entity component, its (sim_time s, value) pairs — independent of how rerun chunked
    the rows."""
    out = {}
    for col in df.columns:
        if col in ("rerun_segment_id", "sim_time"):
            continue
        pairs = []
        for t, v in zip(df["sim_time"], df[col], strict=True):
            if v is None or (isinstance(v, float) and math.isnan(v)):
                continue
            pairs.append((t.total_seconds() if hasattr(t, "total_seconds") else -1.0, repr(v)))
        out[col] = sorted(pairs)
    return out


def test_tlog_is_pymavlink_format_and_holds_every_message(tmp_path: Path) -> None:
    msgs = _flight_messages()
    _record(msgs, tmp_path / "f.tlog", None)
    raw = (tmp_path / "f.tlog").read_bytes()
    first = bytes(msgs[0].get_msgbuf())
    assert raw[: 8 + len(first)] == tlog_record(int(T0_WALL_S * 1e6), first)
    conn = mavutil_connection(str(tmp_path / "f.tlog"), 246, 191)
    back = []
    while (m := conn.recv_msg()) is not None:
        back.append(m)
    assert [(m.get_type(), m.get_srcSystem(), m.get_seq()) for m in back] == [
        (m.get_type(), m.get_srcSystem(), m.get_seq()) for m in msgs
    ]
    assert [m._timestamp for m in back[:3]] == pytest.approx(
        [T0_WALL_S, T0_WALL_S + 0.001, T0_WALL_S + 0.002], abs=2e-6
    )
    item = next(m for m in back if m.get_type() == "MISSION_ITEM_INT")
    assert (item.target_system, item.x, item.z) == (1, 473977690, 2.0)


def test_rrd_loads_back_with_entities_and_sim_time_range(tmp_path: Path) -> None:
    _record(_flight_messages(), tmp_path / "f.tlog", tmp_path / "f.rrd")
    df = _read_rrd({"live": tmp_path / "f.rrd"})["live"]
    content = _content(df)
    expected = [
        "/world:ViewCoordinates:xyz",
        "/world/arena:LineStrips3D:strips",
        "/world/vehicle/1:Transform3D:translation",
        "/world/vehicle/1:Transform3D:quaternion",
        "/world/vehicle/1/body:Boxes3D:half_sizes",
        "/world/trail/1:LineStrips3D:strips",
        "/world/setpoint/1:Points3D:positions",
        "/world/mission/1/points:Points3D:positions",
        "/world/uncertainty/1:Ellipsoids3D:half_sizes",
        "/plots/1/attitude:Scalars:scalars",
        "/plots/1/velocity:Scalars:scalars",
        "/plots/1/battery:Scalars:scalars",
        "/plots/1/actuators:Scalars:scalars",
        "/plots/1/rates:Scalars:scalars",
        "/plots/1/position_error:Scalars:scalars",
        "/plots/1/velocity_cmd:Scalars:scalars",
        "/plots/1/truth_error/position:Scalars:scalars",
        "/plots/1/truth_error/attitude:Scalars:scalars",
        "/world/truth/1:Transform3D:translation",
        "/world/truth/1/body:Boxes3D:half_sizes",
        "/plots/1/estimator:Scalars:scalars",
        "/events/1/mode:TextLog:text",
        "/events/1/arming:TextLog:text",
        "/events/1/statustext:TextLog:text",
    ]
    missing = [c for c in expected if c not in content]
    assert not missing, missing
    pose_times = [t for t, _ in content["/world/vehicle/1:Transform3D:translation"]]
    assert min(pose_times) == pytest.approx(10.0) and max(pose_times) == pytest.approx(12.0)
    # The reader gives one row per sim_time (latest at that time): one per 0.05 s tick.
    assert pose_times == pytest.approx([10.0 + 0.05 * i for i in range(41)])
    modes = [(t, v) for t, v in content["/events/1/mode:TextLog:text"]]
    # The first HEARTBEAT comes before any time-stamped message: it sits at sim_time 0.
    assert [t for t, _ in modes] == pytest.approx([0.0, 11.0])
    assert "mode - -> HOLD" in modes[0][1] and "mode HOLD -> MISSION" in modes[1][1]
    assert content["/events/1/arming:TextLog:text"] == [
        (pytest.approx(11.0), "array(['armed'], dtype=object)")
    ]
    statustext = content["/events/1/statustext:TextLog:text"]
    assert len(statustext) == 1 and "Battery low" in statustext[0][1]
    # The mission is drawn where its items are: 3 m north, then 3 m north 3 m east, 2 m up.
    origin = ORIGIN_GEO
    rows = df["/world/mission/1/points:Points3D:positions"].dropna()
    pts = rows.iloc[-1]
    want = [
        origin.to_ned(lat / 1e7, lon / 1e7, 490.0)
        for lat, lon in [(473977690, 85455940), (473977690, 85456337)]
    ]
    for got, exp in zip(pts, want, strict=True):
        assert list(got) == pytest.approx(list(exp), abs=1e-3)


def test_truth_beside_the_estimate_and_their_difference_per_instant(tmp_path: Path) -> None:
    _record(_flight_messages(), tmp_path / "f.tlog", tmp_path / "f.rrd")
    df = _read_rrd({"live": tmp_path / "f.rrd"})["live"]
    col = "/plots/1/truth_error/position:Scalars:scalars"
    rows = df[["sim_time", col]].dropna()
    # Truth and estimate of the same instant are paired: one difference per 0.05 s tick.
    times = [t.total_seconds() for t in rows["sim_time"]]
    assert times == pytest.approx([10.0 + 0.05 * i for i in range(41)])
    # 1e-7 deg of latitude is 1.1 cm: that is as close as HIL_STATE_QUATERNION carries truth.
    for err in rows[col]:
        assert list(err) == pytest.approx(list(TRUTH_OFFSET_NED_M), abs=0.008)
    att = df["/plots/1/truth_error/attitude:Scalars:scalars"].dropna()
    # float32 quaternions: the angle between two is good to about 1e-4 rad near zero.
    assert [float(a[0]) for a in att] == pytest.approx([0.01] * 41, abs=1e-4)
    truth = df["/world/truth/1:Transform3D:translation"].dropna()
    est = df["/world/vehicle/1:Transform3D:translation"].dropna()
    assert len(truth) == len(est) == 41
    actuators = df["/plots/1/actuators:Scalars:scalars"].dropna()
    assert list(actuators.iloc[0]) == [1600.0, 1620.0, 1500.0, 1500.0]


def test_rrd_shows_the_flock_graph_separation_spheres_and_reference(tmp_path: Path) -> None:
    rx = dialect.codec(0, 0)
    out: list[Any] = []
    for sysid, east in ((1, 0.0), (2, 1.5), (3, 6.0)):
        veh = dialect.codec(sysid, 1)
        for tick in range(30):
            t_ms = 10_000 + 50 * tick
            for m in (
                veh.local_position_ned_encode(t_ms, 0.0, east, -1.5, 0.0, 0.0, 0.0),
                veh.us_flock_status_encode(
                    t_ms * 1000, 1.5, 0.2, 2.5, -1.5, 0, 0, 0, 0.1, 0, 0, 0, 2, 0, 0, 0, 0, 0.02,
                    0.1,
                ),
            ):  # fmt: skip
                out.extend(rx.parse_buffer(pack_message(veh, m)) or [])
    _record(out, tmp_path / "f.tlog", tmp_path / "f.rrd")
    content = _content(_read_rrd({"live": tmp_path / "f.rrd"})["live"])
    assert "/world/separation/2:Ellipsoids3D:half_sizes" in content
    assert "/world/flock/reference/1:Points3D:positions" in content
    strips = content["/world/flock/graph:LineStrips3D:strips"]
    assert strips and "1.5" in strips[-1][1]  # vehicles 1 and 2 joined (1.5 m apart)
    assert "6.0" not in strips[-1][1]  # vehicle 3 is 4.5 m from the nearest: no edge


def test_converter_output_equals_live_recording(tmp_path: Path) -> None:
    _record(_flight_messages(), tmp_path / "f.tlog", tmp_path / "live.rrd")
    n = convert_tlog(tmp_path / "f.tlog", tmp_path / "conv.rrd", recording_id="r")
    assert n == len(_flight_messages())
    frames = _read_rrd({"live": tmp_path / "live.rrd", "conv": tmp_path / "conv.rrd"})
    live, conv = _content(frames["live"]), _content(frames["conv"])
    assert sorted(live) == sorted(conv)
    for col in live:
        assert live[col] == conv[col], col


def test_converter_rejects_missing_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        convert_tlog(tmp_path / "none.tlog", tmp_path / "x.rrd")
    (tmp_path / "empty.tlog").write_bytes(b"")
    with pytest.raises(ValueError, match="no MAVLink"):
        convert_tlog(tmp_path / "empty.tlog", tmp_path / "x.rrd")


def test_live_session_tlog_holds_commands_sent_and_acks(tmp_path: Path) -> None:
    rec = SessionRecorder(tmp_path / "s.tlog", tmp_path / "s.rrd")
    fleet = Fleet(["udpin:127.0.0.1:0"], recorder=rec, timeout_s=0.3).start()
    peer = ScriptedPeer(3, fleet.links[0].address).start()
    try:
        assert fleet.wait_for_vehicles(1, 5.0) == [3]
        assert fleet.arm(3)[3].ok
        time.sleep(0.3)
    finally:
        peer.stop()
        fleet.close()
        rec.close()
    conn = mavutil_connection(str(tmp_path / "s.tlog"), 246, 191)
    seen = []
    while (m := conn.recv_msg()) is not None:
        seen.append((m.get_srcSystem(), m.get_type()))
    assert (246, "COMMAND_LONG") in seen and (3, "COMMAND_ACK") in seen
    assert (246, "HEARTBEAT") in seen and (3, "LOCAL_POSITION_NED") in seen
    assert seen.index((246, "COMMAND_LONG")) < seen.index((3, "COMMAND_ACK"))
    df = _read_rrd({"s": tmp_path / "s.rrd"})["s"]
    assert "/world/vehicle/3:Transform3D:translation" in df.columns


CHILD = textwrap.dedent(
    """
    import sys, time
    import dialect
    from gcs.links import pack_message
    from gcs.telemetry_log import SessionRecorder
    rec = SessionRecorder(sys.argv[1] + "/k.tlog", sys.argv[1] + "/k.rrd")
    mav, rx = dialect.codec(1, 1), dialect.codec(0, 0)
    t0 = time.monotonic()
    print("started", flush=True)
    while True:
        ms = int((time.monotonic() - t0) * 1000)
        rec.record(rx.parse_buffer(pack_message(mav, mav.attitude_encode(ms, 0, 0, 0, 0, 0, 0)))[0])
        time.sleep(0.01)
    """
)


def test_killed_gcs_loses_at_most_about_a_second(tmp_path: Path, capsys: Any) -> None:
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "started"
        t0 = time.monotonic()
        time.sleep(2.5)
        killed_at_s = time.monotonic() - t0
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    conn = mavutil_connection(str(tmp_path / "k.tlog"), 246, 191)
    last_ms = 0
    while (m := conn.recv_msg()) is not None:
        last_ms = m.time_boot_ms
    # Flushed every second: what was recorded more than ~1 s before the kill is on disk.
    # (0.2 s slack: the child's clock starts a little before the "started" line arrives.)
    assert last_ms / 1000.0 >= killed_at_s - 1.0 - 0.2, (last_ms, killed_at_s)
    df = _read_rrd({"k": tmp_path / "k.rrd"})["k"]
    assert df["sim_time"].max().total_seconds() >= killed_at_s - 1.0 - 0.2
    # No footer (the kill came before close), and the open marker names it.
    rrd = tmp_path / "k.rrd"
    assert "footer" in verify(rrd)
    assert left_open(tmp_path) == [rrd]
    shutil.copy(rrd, tmp_path / "copy.rrd")
    # The next GCS started on the folder repairs it and says so.
    assert main(
        [
            "-c",
            "udpin:127.0.0.1:0",
            "--log-dir",
            str(tmp_path),
            "--discover-timeout",
            "0.1",
            "status",
        ]
    ) in (0, 1)
    err = capsys.readouterr().err
    assert f"{rrd}: repaired" in err and "footer written" in err, err
    assert verify(rrd) == "" and left_open(tmp_path) == [] and not open_marker(rrd).exists()
    assert not (tmp_path / "k.backup.rrd").exists()
    repaired = _read_rrd({"k": rrd})["k"]
    assert repaired["sim_time"].max() == df["sim_time"].max()  # nothing lost in the repair
    # `gcs convert FILE.rrd` repairs one in place too.
    out = io.StringIO()
    assert main(["convert", str(tmp_path / "copy.rrd")], out=out) == 0
    assert "repaired" in out.getvalue() and verify(tmp_path / "copy.rrd") == ""
    assert main(["convert", str(tmp_path / "copy.rrd")], out=out) == 0
    assert "nothing to repair" in out.getvalue()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_gcs_ended_by_a_signal_closes_its_recording(tmp_path: Path, sig: signal.Signals) -> None:
    port = _free_udp_port()
    logs = tmp_path / "logs"
    cmd = [sys.executable, "-m", "ultraswarm", "gcs", "-c", f"udpin:127.0.0.1:{port}"]
    cmd += ["--log-dir", str(logs), "-t", "1", "wait", "armed", "--timeout", "60"]
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen(
        cmd,
        cwd=repo,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # SIGINT as a terminal's Ctrl-C delivers it, even when the suite runs as a background
        # job (which starts with SIGINT ignored, and the ignore is inherited)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    peer = ScriptedPeer(1, ("127.0.0.1", port)).start()  # disarmed: the wait never ends
    try:
        # Until a second or more of telemetry is on disk (the tlog is flushed every second).
        deadline = time.monotonic() + 30.0
        while (
            time.monotonic() < deadline
            and sum(p.stat().st_size for p in logs.glob("*.tlog")) < 8000
        ):
            time.sleep(0.1)
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=30)
    finally:
        peer.stop()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == {signal.SIGTERM: 128 + 15, signal.SIGINT: 130}[sig], err
    (rrd,) = logs.glob("*.rrd")
    assert "session log:" in err
    assert verify(rrd) == "", "the recording was not closed"
    assert not open_marker(rrd).exists() and left_open(logs) == []
    df = _read_rrd({"s": rrd})["s"]
    assert df["/world/vehicle/1:Transform3D:translation"].notna().sum() > 10


def test_verify_names_the_complaint_on_rerun_s_first_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """rerun's first run on a machine (no config yet) prints a welcome banner before its
    complaint; verify still says what is wrong with the file (CI's fresh machine met it)."""
    rrd = tmp_path / "cut.rrd"
    _record(_flight_messages(), tmp_path / "cut.tlog", rrd)
    rrd.write_bytes(rrd.read_bytes()[: rrd.stat().st_size // 2])  # the footer cut off
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "fresh-config"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "fresh-data"))
    # rerun keeps quiet (no banner, no config written) where CI or RERUN_ANALYTICS is set,
    # as on the CI machine; a user's first run has neither.
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv("RERUN_ANALYTICS", raising=False)
    problem = verify(rrd)
    assert (tmp_path / "fresh-config" / "rerun").is_dir(), "rerun did not see a first run"
    assert str(rrd) in problem and "welcome" not in problem.lower(), problem
