"""`ultraswarm gcs` one-shot commands and the shell, against scripted vehicles on loopback UDP."""

from __future__ import annotations

import io
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from gcs.cli import build_parser, main
from gcs.commands import GcsSession
from gcs.fleet import Fleet
from gcs.scripted_peer import PeerScript, ScriptedPeer
from gcs.shell import GcsShell

pytestmark = pytest.mark.contract

DATA = Path(__file__).resolve().parents[1] / "data" / "gcs"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def port_and_peers() -> Iterator[tuple[int, list[ScriptedPeer]]]:
    port = _free_udp_port()
    peers = [
        ScriptedPeer(i, ("127.0.0.1", port), PeerScript(heartbeat_hz=10.0)).start()
        for i in (1, 2, 3)
    ]
    yield port, peers
    for p in peers:
        p.stop()


def _run(port: int, tmp_path: Path, *words: str) -> tuple[int, str]:
    out = io.StringIO()
    argv = [
        "-c",
        f"udpin:127.0.0.1:{port}",
        "--vehicles",
        "3",
        "--timeout",
        "0.3",
        "--retries",
        "1",
        "--log-dir",
        str(tmp_path / "logs"),
        *words,
    ]
    return main(argv, out=out), out.getvalue()


def test_parser_reads_the_documented_script_form() -> None:
    args = build_parser().parse_args(
        ["--connect", "udpin:0.0.0.0:14550", "--target", "all", "mission", "upload", "m.plan"]
    )
    assert (args.connect, args.target, args.command, args.action) == (
        ["udpin:0.0.0.0:14550"],
        "all",
        "mission",
        "upload",
    )
    assert str(args.file) == "m.plan"


def test_usage_errors_exit_2_without_touching_the_network() -> None:
    assert main(["mode", "WARP"]) == 2
    assert main(["-g", "7=1,2", "status"]) == 2
    assert main(["-c", "carrier-pigeon:1", "status"]) == 2


def test_mission_upload_prints_each_vehicles_ack(port_and_peers, tmp_path: Path) -> None:
    port, peers = port_and_peers
    # One mission for three vehicles would fly them through the same points: refused first.
    rc, text = _run(port, tmp_path, "mission", "upload", str(DATA / "square.plan"))
    assert rc == 1 and text.count("REFUSED") == 3 and "vehicles 1 and 2 (0.00 m)" in text
    assert all(p.messages("MISSION_COUNT") == [] for p in peers)
    rc, text = _run(port, tmp_path, "mission", "upload", str(DATA / "square.plan"), "--force")
    assert rc == 0, text
    lines = [line for line in text.splitlines() if line.startswith("upload vehicle")]
    assert [line.split(":")[0] for line in lines] == [f"upload vehicle {i}" for i in (1, 2, 3)]
    assert all("ACCEPTED" in line for line in lines)
    assert all(len(p.mission) == 6 for p in peers)
    assert list((tmp_path / "logs").glob("*.tlog")) and list((tmp_path / "logs").glob("*.rrd"))


def test_malformed_mission_names_the_line_and_sends_nothing(port_and_peers, tmp_path: Path) -> None:
    port, peers = port_and_peers
    bad = tmp_path / "bad.waypoints"
    lines = (DATA / "square.waypoints").read_text().splitlines()
    fields = lines[3].split("\t")
    fields[3] = "sixteen"  # the command column of seq 2, file line 4
    lines[3] = "\t".join(fields)
    bad.write_text("\n".join(lines) + "\n")
    rc, text = _run(port, tmp_path, "mission", "upload", str(bad))
    assert rc == 1 and "line 4" in text and "nothing was sent" in text
    assert all(p.messages("MISSION_COUNT") == [] for p in peers)


def test_goto_refuses_one_point_for_a_group_and_spreads_it(port_and_peers, tmp_path: Path) -> None:
    port, _ = port_and_peers
    rc, text = _run(port, tmp_path, "goto", "2", "1", "-1.5")
    assert rc == 1 and text.count("REFUSED") == 3
    assert "goto refused: vehicles 1 and 2 (0.00 m)" in text and "keep-out 1 m" in text
    rc, text = _run(port, tmp_path, "goto", "2", "1", "-1.5", "--spread", "line")
    assert rc == 0 and text.count("ACCEPTED") == 3, text
    rc, text = _run(port, tmp_path, "-t", "1,2", "goto", "2", "1", "-1.5", "--force")
    assert rc == 0 and text.count("ACCEPTED") == 2


def test_flock_offset_pattern_params_and_table(port_and_peers, tmp_path: Path) -> None:
    port, peers = port_and_peers
    rc, text = _run(port, tmp_path, "flock", "offset", "--pattern", "line", "--spacing", "2")
    assert rc == 0 and text.count("ACCEPTED") == 3, text
    east = [
        m.param6
        for p in peers
        for _, m in p.messages("COMMAND_LONG")
        if m.command == 43100  # MAV_CMD_US_FLOCK_OFFSET
    ]
    assert sorted(east) == pytest.approx([-2.0, 0.0, 2.0])  # each its own slot of the line
    rc, text = _run(port, tmp_path, "flock", "offset", "0", "0", "0")
    assert rc == 1 and text.count("REFUSED") == 3  # three vehicles on one spot
    rc, text = _run(port, tmp_path, "-t", "2", "flock", "params", "separation_radius=2.5")
    assert rc == 0 and peers[1].script.flock_params[4] == pytest.approx(2.5)
    rc, text = _run(port, tmp_path, "-t", "2", "flock", "params")
    assert rc == 0 and "separation_radius=2.5" in text
    rc, text = _run(port, tmp_path, "flock", "status")
    assert rc == 0 and text.splitlines()[0].split()[:3] == ["id", "mode", "flock"]
    assert "flock: 3 vehicles, closest" in text


def test_target_list_arm_and_wait(port_and_peers, tmp_path: Path) -> None:
    port, peers = port_and_peers
    rc, text = _run(port, tmp_path, "-t", "1,3", "arm")
    assert rc == 0 and "arm vehicle 1: ACCEPTED" in text and "vehicle 2" not in text
    assert [p.armed for p in peers] == [True, False, True]
    rc, text = _run(port, tmp_path, "-g", "odd=1,3", "-t", "odd", "wait", "armed", "--timeout", "2")
    assert rc == 0 and text.count("REACHED") == 2
    rc, text = _run(port, tmp_path, "wait", "mission-complete", "--timeout", "0.3")
    assert rc == 1 and text.count("TIMEOUT") == 3


def test_param_save_load_diff_round_trip(port_and_peers, tmp_path: Path) -> None:
    port, peers = port_and_peers
    rc, text = _run(port, tmp_path, "-t", "2", "param", "load", str(DATA / "tuning.parm"))
    assert rc == 0 and "3/3 set" in text
    assert peers[1].script.params["MPC_Z_VEL_MAX_UP"] == pytest.approx(0.8)
    saved = tmp_path / "v2.params"
    rc, _ = _run(port, tmp_path, "-t", "2", "param", "save", str(saved))
    assert rc == 0 and saved.read_text().splitlines()[-1].startswith("2\t1\t")
    rc, text = _run(port, tmp_path, "-t", "2", "param", "diff", str(DATA / "tuning.params"))
    assert rc == 0 and "same as" in text
    rc, text = _run(port, tmp_path, "-t", "1", "param", "diff", str(DATA / "tuning.params"))
    assert rc == 1 and "MPC_XY_VEL_MAX" in text  # vehicle 1 kept its 2.0


def test_convert_command_replays_a_session_tlog(port_and_peers, tmp_path: Path) -> None:
    port, _ = port_and_peers
    rc, _ = _run(port, tmp_path, "status")
    assert rc == 0
    tlog = next((tmp_path / "logs").glob("*.tlog"))
    out = io.StringIO()
    assert main(["convert", str(tlog), str(tmp_path / "c.rrd")], out=out) == 0
    assert "messages" in out.getvalue() and (tmp_path / "c.rrd").stat().st_size > 0
    assert main(["convert", str(tmp_path / "nope.tlog"), str(tmp_path / "d.rrd")]) == 1


def test_shell_commands_targets_help_and_completion(port_and_peers) -> None:
    port, peers = port_and_peers
    fleet = Fleet([f"udpin:127.0.0.1:{port}"], timeout_s=0.3, retries=1).start()
    try:
        assert fleet.wait_for_vehicles(3, 5.0) == [1, 2, 3]
        out = io.StringIO()
        shell = GcsShell(GcsSession(fleet, out=out), history_file=None)
        shell.onecmd("target 2")
        shell.onecmd("arm")
        assert [p.armed for p in peers] == [False, True, False]
        shell.onecmd("mode MISSION -t 3")
        assert shell.last_status == 0
        shell.onecmd("group pair 1,3")
        shell.onecmd("target pair")
        shell.onecmd("disarm")
        shell.onecmd("help mission")
        shell.onecmd("mode WARP")
        shell.onecmd("fly away")
        text = out.getvalue()
        assert "arm vehicle 2: ACCEPTED" in text and "mode MISSION vehicle 3: ACCEPTED" in text
        assert "disarm vehicle 1: ACCEPTED" in text and "disarm vehicle 3: ACCEPTED" in text
        assert "upload" in text and "invalid choice" in text and "unknown command 'fly'" in text
        assert shell.completenames("mi") == ["mission"]
        assert "OFFBOARD" in shell.completedefault("OFF", "mode OFF", 5, 8)
        assert shell.completedefault("", "param ", 6, 6)[:2] == ["list", "get"]
        shell.onecmd("param list")
        assert "MPC_XY_VEL_MAX" in shell.completedefault("MPC_X", "param get MPC_X", 10, 15)
        assert shell.onecmd("quit") is True
    finally:
        fleet.close()


def test_manual_keyboard_streams_sticks_from_a_terminal(port_and_peers, tmp_path: Path) -> None:
    import os
    import pty
    import select
    import subprocess
    import sys
    import time

    port, peers = port_and_peers
    master, slave = pty.openpty()
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ultraswarm",
            "gcs",
            "-c",
            f"udpin:127.0.0.1:{port}",
            "--vehicles",
            "3",
            "--no-log",
            "-t",
            "2",
            "manual",
        ],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        cwd=repo,
        close_fds=True,
    )
    os.close(slave)
    try:
        out = b""
        deadline = time.monotonic() + 20.0
        while b"quit" not in out and time.monotonic() < deadline:
            # The key help is printed once streaming starts.
            if select.select([master], [], [], 0.2)[0]:
                out += os.read(master, 4096)
        assert b"quit" in out, out
        os.write(master, b"ww")  # pitch forward twice: x = 0.2
        time.sleep(0.3)
        os.write(master, b"r")  # throttle up: z = 0.6
        time.sleep(0.5)
        os.write(master, b"x")
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    got = [m for _, m in peers[1].messages("MANUAL_CONTROL")]
    assert got and all(m.target == 2 for m in got)
    assert (got[0].x, got[0].z) == (0, 500)
    assert (got[-1].x, got[-1].y, got[-1].z, got[-1].r) == (200, 0, 600, 0)
    stamps = [t for t, m in peers[1].messages("MANUAL_CONTROL")]
    assert len(stamps) / (stamps[-1] - stamps[0]) >= 10.0
    assert peers[0].messages("MANUAL_CONTROL") == []
