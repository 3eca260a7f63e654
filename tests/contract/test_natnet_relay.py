"""The relay on a real client library: an emulated Motive streams NatNet, libmotioncapture reads
it, the relay serves ATT_POS_MOCAP and neighbour lists and flags bad bodies (in a network
namespace of its own, tests/netns.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from tests.netns import run_in_netns, why_unavailable

pytest.importorskip("motioncapture")
pytestmark = pytest.mark.contract
REPO = Path(__file__).resolve().parents[2]
WHY = why_unavailable()

BODIES = (
    (REPO / "tests/data/scenarios/bodies/arena.toml").read_text()
    + """
[[body]]
name = "heli3"
sysid = 3
"""
)


@pytest.mark.skipif(bool(WHY), reason=WHY)
def test_natnet_stream_relayed_with_bad_bodies_flagged(tmp_path: Path) -> None:
    bodies = tmp_path / "bodies.toml"
    bodies.write_text(BODIES)
    frames = 240  # 2 s at 120 Hz
    result = run_in_netns(
        [sys.executable, "tests/contract/natnet_relay_check.py", str(bodies), str(frames)],
        timeout_s=60,
        cwd=str(REPO),
    )
    assert result.returncode == 0, result.stderr
    r = json.loads(result.stdout.splitlines()[-1])
    assert r["frames_read"] == frames
    st = r["stats"]
    # heli1 moves all along, one 2 m jump (out and back) flagged and settled
    assert st["heli1"]["jumps"] == 2 and st["heli1"]["settling"] == 10
    assert st["heli1"]["good"] >= r["frames_read"] - 15
    # heli2 renamed halfway: missing from then on, its new name unknown and never relayed
    assert st["heli2"]["missing"] >= frames // 2 - 5
    assert r["unknown"] == {"heli2_new": st["heli2"]["missing"]}
    # heli3's markers lost halfway
    assert st["heli3"]["missing"] >= frames // 2 - 5 and st["heli3"]["good"] <= frames // 2
    whats = {(n, w) for _t, n, w in r["events"]}
    assert {("heli2", "missing"), ("heli2_new", "unknown body"), ("heli3", "missing"),
            ("heli1", "jump")} <= whats  # fmt: skip
    links = {link["sysid"]: link for link in r["links"]}
    assert set(links) == {1, 2, 3}
    # every ATT_POS_MOCAP carried a pose the emulator sent (matched by position)
    assert r["e2e_count"] == r["received"]["ATT_POS_MOCAP"] > 0
    assert r["received"]["US_NEIGHBOR_LIST"] > 0 and max(r["neighbor_counts"]) == 2
    for sysid, link in links.items():
        assert 60.0 < link["rate_hz"] <= 101.0, sysid  # relay pose rate 100 Hz, mocap 120 Hz
        assert 6.5 <= link["latency_median_ms"] < 30.0, sysid  # declared 6.5 ms + the relay's
    print(
        "\nrelay per vehicle: "
        + "; ".join(
            f"{s}: {link['rate_hz']:.1f} Hz, capture->send median {link['latency_median_ms']:.1f}"
            f" ms p95 {link['latency_p95_ms']:.1f} ms"
            for s, link in sorted(links.items())
        )
        + f"; emulator->vehicle median {r['e2e_ms'][0]:.2f} ms p95 {r['e2e_ms'][1]:.2f} ms"
    )


@pytest.mark.skipif(bool(WHY), reason=WHY)
def test_relay_command_reads_optitrack_and_reports_per_vehicle(tmp_path: Path) -> None:
    result = run_in_netns(
        [sys.executable, "tests/contract/natnet_cli_check.py",
         str(REPO / "tests/data/scenarios/bodies/arena.toml")],
        timeout_s=60,
        cwd=str(REPO),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    out = result.stdout
    received = int(out.rsplit("received ", 1)[1])
    assert received > 150  # about 3 s at up to 100 Hz
    # the periodic and the final report: the vehicle's figures, heli2 of the file never seen
    assert out.count("vehicle 1:") >= 2 and "Hz, latency median" in out
    assert "body heli1:" in out and "0 missing" in out.split("body heli1:")[-1].split("\n")[0]
    heli2 = out.split("body heli2:")[-1].split("\n")[0]
    assert " 0 good" in heli2 and "missing" in heli2
