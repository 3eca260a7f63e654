"""Simulated mocap: latency, noise, capture rate, dropouts, tracked volume; the recording format
and ReplayMocap."""

from __future__ import annotations

import io
import math
from dataclasses import replace

import numpy as np
import pytest

from flightcore.rotation import quat_from_euler, quat_multiply, quat_to_rotmat
from sitl.mocap import (
    MocapConfig,
    MocapCsvWriter,
    MocapSample,
    ReplayMocap,
    SimulatedMocap,
    UdpCsvMocap,
    read_mocap_csv,
)
from sitl.sensors.overrides import apply_overrides
from sitl.truth import TruthState

pytestmark = pytest.mark.unit

NO_DROPOUTS = MocapConfig(dropout_prob=0.0)


def kinematic_truth(sysid: int, t_us: int) -> TruthState:
    """Vehicle sysid on a straight line from a grid point near the arena centre, velocity (0.4,
    -0.2, 0.01 * sysid) m/s, yawing at 0.3 rad/s: inside the 6 m radius for 10 s."""
    t_s = t_us * 1e-6
    p0 = np.array([float(sysid % 5) - 2.0, -0.5 * (sysid // 5), -1.5])
    v = np.array([0.4, -0.2, 0.01 * sysid])
    return TruthState(
        t_us=t_us,
        pos_ned_m=p0 + v * t_s,
        vel_ned_mps=v,
        q_ned_frd=quat_from_euler(0.05, -0.03, 0.3 * t_s + 0.1 * sysid),
        omega_frd_radps=np.zeros(3),
        accel_frd_mps2=np.array([0.0, 0.0, -9.81]),
        rotor_speed_radps=(210.0, 230.0),
        on_ground=False,
    )


def run_capture(mocap: SimulatedMocap, sysids, seconds: float, step_us: int = 1000):
    """observe and poll every step_us; returns (t_poll_us, sample) for each sample delivered."""
    out: list[tuple[int, MocapSample]] = []
    for k in range(round(seconds * 1e6 / step_us)):
        t = k * step_us
        mocap.observe(t, {i: kinematic_truth(i, t) for i in sysids})
        out.extend((t, s) for s in mocap.poll(t))
    return out


def test_sample_appears_exactly_after_the_latency():
    mocap = SimulatedMocap(replace(NO_DROPOUTS, latency_s=0.0065), seed=1)
    assert mocap.observe(10_000, {1: kinematic_truth(1, 10_000)})
    assert mocap.poll(16_499) == []
    (s,) = mocap.poll(16_500)
    assert s.sysid == 1 and s.capture_t_us == 10_000
    assert mocap.poll(20_000) == []  # delivered once


def test_capture_rate_from_fast_observe_calls():
    delivered = run_capture(SimulatedMocap(NO_DROPOUTS, seed=2), [1], 1.0, step_us=250)
    captures = [s.capture_t_us for _, s in delivered]
    # Captures at the first grid point of each 8333 us period; the last (991.75 ms) is delivered
    # 6.5 ms later, still within the second.
    assert len(captures) == 120
    assert set(np.diff(captures)) <= {8250, 8500}  # 1/120 s on a 250 us grid


def test_position_and_attitude_noise_match_the_settings():
    cfg = replace(NO_DROPOUTS, pos_sigma_m=0.001, att_sigma_rad=0.002)
    delivered = run_capture(SimulatedMocap(cfg, seed=3), [1, 2, 3], 10.0, step_us=2500)
    pos_err, att_err = [], []
    for _, s in delivered:
        t = kinematic_truth(s.sysid, s.capture_t_us)
        pos_err.append(s.pos_ned_m - t.pos_ned_m)
        conj = t.q_ned_frd * np.array([1, -1, -1, -1])
        dq = quat_multiply(conj, s.q_ned_frd)
        att_err.append(2.0 * dq[1:] * np.sign(dq[0]))
    pos_arr, att_arr = np.array(pos_err), np.array(att_err)
    assert len(pos_arr) > 3500
    np.testing.assert_allclose(np.std(pos_arr, axis=0), 0.001, rtol=0.05)
    np.testing.assert_allclose(np.std(att_arr, axis=0), 0.002, rtol=0.05)
    np.testing.assert_allclose(np.mean(pos_arr, axis=0), 0.0, atol=1e-4)


def test_dropouts_per_vehicle_fraction_and_length():
    p, mean_len = 0.02, 5.0
    cfg = replace(NO_DROPOUTS, dropout_prob=p, dropout_mean_frames=mean_len,
                  dropout_prob_by_sysid={2: 0.0})  # fmt: skip
    mocap = SimulatedMocap(cfg, seed=4)
    frames = 0
    seen: dict[int, list[int]] = {1: [], 2: []}
    for k in range(30_000):
        t = k * mocap.period_us
        # Hovering in place: 250 s of flight would carry the line trajectory out of the arena.
        if mocap.observe(t, {i: replace(kinematic_truth(i, 0), t_us=t) for i in (1, 2)}):
            frames += 1
        for s in mocap.poll(t):
            seen[s.sysid].append(s.capture_t_us)
    captured = set(seen[1])
    lost = np.array([k * mocap.period_us not in captured for k in range(frames - 1)])
    # Two-state chain: lost fraction p / (p + 1/L) = 0.0909 (std about 0.005 here).
    assert lost.mean() == pytest.approx(p / (p + 1.0 / mean_len), abs=0.015)
    starts = np.flatnonzero(np.diff(lost.astype(int)) == 1)
    assert lost.sum() / len(starts) == pytest.approx(mean_len, rel=0.15)
    assert len(seen[2]) == frames - 1  # this vehicle never drops out


def test_mocap_config_from_a_scenario_table():
    cfg = apply_overrides(MocapConfig(), {"rate_hz": 200.0, "dropout_prob_by_sysid": {"3": 0.5}})
    assert cfg.rate_hz == 200.0 and cfg.dropout_prob_by_sysid == {3: 0.5}
    with pytest.raises(ValueError, match="dropout_prob_by_sysid"):
        MocapConfig(dropout_prob_by_sysid={"x": 0.5})  # type: ignore[dict-item]
    with pytest.raises(ValueError, match=r"1\.\.250"):
        MocapConfig(dropout_prob_by_sysid={251: 0.5})


def test_vehicle_outside_the_tracked_volume_is_not_seen():
    mocap = SimulatedMocap(NO_DROPOUTS, seed=5)
    inside = kinematic_truth(1, 0)
    outside = replace(kinematic_truth(2, 0), pos_ned_m=np.array([5.0, 4.0, -1.0]))  # r = 6.4 m
    mocap.observe(0, {1: inside, 2: outside})
    assert [s.sysid for s in mocap.poll(10_000)] == [1]


def test_each_vehicle_keeps_its_noise_when_another_joins():
    a = run_capture(SimulatedMocap(MocapConfig(), seed=6), [1], 0.3)
    b = run_capture(SimulatedMocap(MocapConfig(), seed=6), [1, 2], 0.3)
    one = [s.pos_ned_m for _, s in a]
    same = [s.pos_ned_m for _, s in b if s.sysid == 1]
    assert len(one) == len(same) and all(
        np.array_equal(x, y) for x, y in zip(one, same, strict=True)
    )


def test_observe_rejects_time_going_back_and_bad_truth():
    mocap = SimulatedMocap(MocapConfig(), seed=0)
    mocap.observe(50_000, {1: kinematic_truth(1, 50_000)})
    with pytest.raises(ValueError, match="before"):
        mocap.observe(40_000, {1: kinematic_truth(1, 40_000)})
    bad = replace(kinematic_truth(1, 60_000), pos_ned_m=np.array([np.inf, 0.0, 0.0]))
    with pytest.raises(ValueError, match="bad pose"):
        mocap.observe(60_000, {1: bad})
    with pytest.raises(ValueError, match="dropout_prob"):
        MocapConfig(dropout_prob=2.0)
    with pytest.raises(ValueError, match="sysid"):
        MocapSample(0, 0, np.zeros(3), np.array([1.0, 0, 0, 0]))


def test_recording_round_trip_and_replay_timing():
    buf = io.StringIO()
    writer = MocapCsvWriter(buf)
    mocap = SimulatedMocap(replace(NO_DROPOUTS, latency_s=0.0), seed=7, recorder=writer)
    live = run_capture(mocap, [1, 3], 0.2, step_us=2000)
    writer.flush()
    text = buf.getvalue()
    assert text.splitlines()[:2] == ["# ultraswarm-mocap v1", "t_us,sysid,n,e,d,qw,qx,qy,qz"]
    recorded = read_mocap_csv(io.StringIO(text))
    assert len(recorded) == len(live)
    for (_, a), b in zip(live, recorded, strict=True):
        assert (a.sysid, a.capture_t_us) == (b.sysid, b.capture_t_us)
        np.testing.assert_allclose(a.pos_ned_m, b.pos_ned_m, atol=1e-6)
        np.testing.assert_allclose(a.q_ned_frd, b.q_ned_frd, atol=1e-6)

    replay = ReplayMocap(io.StringIO(text), latency_s=0.005, time_offset_us=1_000_000)
    first = recorded[0].capture_t_us + 1_000_000
    assert replay.poll(first + 4999) == []
    got = replay.poll(first + 5000)
    assert got and all(s.capture_t_us == first for s in got)
    assert replay.remaining == len(recorded) - len(got)


def test_replay_of_a_file(tmp_path):
    path = tmp_path / "flight.csv"
    samples = [
        MocapSample(2, 1000 * k, np.array([0.1 * k, 0.0, -1.0]), quat_from_euler(0, 0, 0.1 * k))
        for k in range(5)
    ]
    with MocapCsvWriter(path) as w:
        w.write_all(samples)
    replay = ReplayMocap(path)
    assert [s.capture_t_us for s in replay.poll(2500)] == [0, 1000, 2000]
    got = replay.poll(10_000)
    assert [s.capture_t_us for s in got] == [3000, 4000]
    R = quat_to_rotmat(got[-1].q_ned_frd)
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(0.4, abs=1e-6)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t_us,sysid\n", "header"),
        ("t_us,sysid,n,e,d,qw,qx,qy,qz\n5,1,0,0,0,1,0,0\n", ":2: expected 9 fields"),
        ("t_us,sysid,n,e,d,qw,qx,qy,qz\n5,1,0,0,0,2,0,0,0\n", ":2: .*unit quaternion"),
        ("t_us,sysid,n,e,d,qw,qx,qy,qz\n5,1,0,0,0,1,0,0,0\n4,1,0,0,0,1,0,0,0\n", ":3: .*back"),
        ("# c\nt_us,sysid,n,e,d,qw,qx,qy,qz\n5,300,0,0,0,1,0,0,0\n", ":3: .*sysid"),
        ("t_us,sysid,n,e,d,qw,qx,qy,qz\n5,1,nan,0,0,1,0,0,0\n", ":2: .*finite"),
    ],
)
def test_bad_recording_names_the_line(text, message):
    with pytest.raises(ValueError, match=message):
        read_mocap_csv(io.StringIO(text))


class FakeReceiver:
    """A non-blocking datagram socket with queued datagrams."""

    def __init__(self, datagrams: list[bytes]) -> None:
        self.datagrams = list(datagrams)

    def recvfrom(self, bufsize: int, /) -> tuple[bytes, object]:
        if not self.datagrams:
            raise BlockingIOError
        return self.datagrams.pop(0), ("10.0.0.9", 40000)

    def close(self) -> None:
        pass


def test_live_udp_feed_rows_become_samples_and_bad_rows_are_counted():
    frame = b"2000,2,1.0,2.0,-1.5,1,0,0,0\n1000,1,0.5,0.0,-1.0,1,0,0,0\n"
    junk = b"# comment\n3000,1,0.5,0.0\nnot,a,row\n"
    rejected = []
    feed = UdpCsvMocap(
        sock=FakeReceiver([frame, junk]), on_reject=lambda row, _e: rejected.append(row)
    )
    got = feed.poll(5000)
    assert [(s.sysid, s.capture_t_us) for s in got] == [(1, 1000), (2, 2000)]
    np.testing.assert_allclose(got[1].pos_ned_m, [1.0, 2.0, -1.5])
    assert (feed.received, feed.rejected) == (2, 2) and len(rejected) == 2
    assert feed.poll(6000) == []


def test_live_udp_feed_stamped_on_arrival():
    feed = UdpCsvMocap(stamp_on_arrival=True, latency_s=0.004,
                       sock=FakeReceiver([b"123,3,0,0,-1,1,0,0,0\n"]))  # fmt: skip
    (s,) = feed.poll(50_000)
    assert s.capture_t_us == 46_000


def test_observe_poses_is_observe_on_arrays():
    """The world's array form captures exactly what observe() captures from truths."""
    by_truth = SimulatedMocap(MocapConfig(dropout_prob=0.1), seed=8)
    by_array = SimulatedMocap(MocapConfig(dropout_prob=0.1), seed=8)
    ids = (1, 2, 5)
    for k in range(200):
        t_us = k * 8_334
        truths = {i: kinematic_truth(i, t_us) for i in (5, 1, 2)}
        pos = np.array([truths[i].pos_ned_m for i in ids])
        q = np.array([truths[i].q_ned_frd for i in ids])
        assert by_truth.observe(t_us, truths) == by_array.observe_poses(t_us, ids, pos, q)
        a, b = by_truth.poll(t_us), by_array.poll(t_us)
        assert [(s.sysid, s.capture_t_us) for s in a] == [(s.sysid, s.capture_t_us) for s in b]
        assert all(
            np.array_equal(x.pos_ned_m, y.pos_ned_m) and np.array_equal(x.q_ned_frd, y.q_ned_frd)
            for x, y in zip(a, b, strict=True)
        )
    with pytest.raises(ValueError, match="ascending"):
        by_array.observe_poses(10**7, (2, 1), pos[:2], q[:2])
