"""The tracking relay: message rates, ATT_POS_MOCAP content, neighbour lists (content, nearest
first, splitting for 16 and 20 vehicles, none), link loss, delay and seq gaps, coasting; and the
RelayService shell with an injected socket and clock. Judged by parsing the bytes with the
dialect's own codec, as a vehicle would."""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import replace

import numpy as np
import pytest

import dialect
from dialect import mavlink
from flightcore.rotation import quat_from_euler
from sitl.mocap import (
    RELAY_COMPID,
    RELAY_SYSID,
    MocapConfig,
    MocapSample,
    RelayConfig,
    ReplayMocap,
    SimulatedMocap,
    TrackingRelay,
)
from sitl.mocap.service import RelayService
from sitl.truth import TruthState

pytestmark = pytest.mark.unit

EXACT_MOCAP = MocapConfig(pos_sigma_m=0.0, att_sigma_rad=0.0, dropout_prob=0.0)
VEL_NED_MPS = np.array([0.4, -0.2, 0.05])


def line_truth(sysid: int, t_us: int) -> TruthState:
    """Vehicles on a 1 m grid, all flying at VEL_NED_MPS, heading 10 * sysid degrees."""
    p0 = np.array([float(sysid % 5) - 2.0, float(sysid // 5) - 2.0, -1.5])
    return TruthState(
        t_us=t_us,
        pos_ned_m=p0 + VEL_NED_MPS * t_us * 1e-6,
        vel_ned_mps=VEL_NED_MPS,
        q_ned_frd=quat_from_euler(0.0, 0.0, math.radians(10.0 * sysid)),
        omega_frd_radps=np.zeros(3),
        accel_frd_mps2=np.array([0.0, 0.0, -9.81]),
        rotor_speed_radps=(210.0, 230.0),
        on_ground=False,
    )


class Receiver:
    """Parses what the relay sends to each vehicle, as that vehicle would."""

    def __init__(self) -> None:
        self.parsers: dict[int, mavlink.MAVLink] = {}
        self.messages: dict[int, list[tuple[int, mavlink.MAVLink_message]]] = defaultdict(list)

    def take(self, t_us: int, packets: list[tuple[int, bytes]]) -> None:
        for dest, data in packets:
            parser = self.parsers.setdefault(dest, dialect.codec(dest, 1))
            msgs = parser.parse_buffer(data) or []
            assert len(msgs) == 1, "one MAVLink message per packet"
            self.messages[dest].extend((t_us, m) for m in msgs)

    def of(self, dest: int, kind: str) -> list[tuple[int, mavlink.MAVLink_message]]:
        return [(t, m) for t, m in self.messages[dest] if m.get_type() == kind]


DEFAULT_RELAY = RelayConfig()


def fly(sysids, seconds: float, relay_cfg: RelayConfig = DEFAULT_RELAY, tick_us: int = 1000,
        mocap_cfg: MocapConfig = EXACT_MOCAP, seed: int = 1):  # fmt: skip
    """A world in miniature: mocap observes every tick, the relay ticks, a receiver parses."""
    mocap = SimulatedMocap(mocap_cfg, seed=seed)
    relay = TrackingRelay(mocap, relay_cfg, seed=seed + 1)
    rx = Receiver()
    for k in range(round(seconds * 1e6 / tick_us)):
        t = k * tick_us
        mocap.observe(t, {i: line_truth(i, t) for i in sysids})
        rx.take(t, relay.tick(t))
    return relay, rx


def frames_of(rx: Receiver, dest: int) -> dict[int, list]:
    """US_NEIGHBOR_LIST messages grouped by seq."""
    frames: dict[int, list] = defaultdict(list)
    for _, m in rx.of(dest, "US_NEIGHBOR_LIST"):
        frames[m.seq].append(m)
    return frames


@pytest.mark.parametrize("tick_us", [1000, 2500, 10_000])
def test_rates_over_one_simulated_second(tick_us):
    _, rx = fly([1, 2, 3], 2.0, tick_us=tick_us)
    for dest in (1, 2, 3):
        for kind, rate_hz in (("ATT_POS_MOCAP", 100), ("US_NEIGHBOR_LIST", 30)):
            assert sum(1 for t, _ in rx.of(dest, kind) if t >= 1_000_000) == rate_hz


def test_pose_rate_is_capped_by_the_capture_rate_and_never_repeats_a_capture():
    _, rx = fly([1], 1.0, RelayConfig(pose_rate_hz=200.0))
    times = [m.time_usec for _, m in rx.of(1, "ATT_POS_MOCAP")]
    assert len(times) == len(set(times))
    assert 118 <= len(times) <= 120  # 120 Hz capture, the first 6.5 ms latency aside


def test_att_pos_mocap_carries_the_capture_time_and_pose_from_the_relay_identity():
    relay, rx = fly([4, 7], 0.5)
    (t_rx, last), *_ = reversed(rx.of(7, "ATT_POS_MOCAP"))
    assert last.get_srcSystem() == RELAY_SYSID == 251
    assert last.get_srcComponent() == RELAY_COMPID == 197
    truth = line_truth(7, last.time_usec)
    assert last.time_usec <= t_rx - 6500  # capture time, not send time: at least the latency
    np.testing.assert_allclose([last.x, last.y, last.z], truth.pos_ned_m, atol=1e-6)
    np.testing.assert_allclose(last.q, truth.q_ned_frd, atol=1e-6)
    assert last.covariance[0] == pytest.approx(0.002**2)
    assert relay.stats.poses == len(rx.of(7, "ATT_POS_MOCAP")) + len(rx.of(4, "ATT_POS_MOCAP"))


def test_neighbor_list_content_nearest_first():
    _, rx = fly([1, 2, 3, 7], 1.0)
    t_rx, m = rx.of(2, "US_NEIGHBOR_LIST")[-1]
    assert (m.part_index, m.part_count, m.count) == (0, 1, 3)
    assert m.time_usec == t_rx
    own = line_truth(2, t_rx).pos_ned_m
    listed = list(m.sysid[: m.count])
    assert sorted(listed) == [1, 3, 7]
    dist = [np.linalg.norm(line_truth(s, t_rx).pos_ned_m - own) for s in listed]
    assert dist == sorted(dist)
    for i, s in enumerate(listed):
        age_ms = m.age[i]
        capture_us = t_rx - 1000 * age_ms
        truth = line_truth(s, capture_us)
        assert 6 <= age_ms <= 16  # 6.5 ms latency plus up to one 8.3 ms capture period
        np.testing.assert_allclose([m.x[i], m.y[i], m.z[i]], truth.pos_ned_m, atol=1e-3)
        np.testing.assert_allclose([m.vx[i], m.vy[i], m.vz[i]], VEL_NED_MPS, atol=1e-3)
        assert m.yaw[i] == 1000 * s  # 10 deg * sysid in cdeg
        assert m.flags[i] == (
            mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID
            | mavlink.US_NEIGHBOR_FLAGS_VELOCITY_VALID
            | mavlink.US_NEIGHBOR_FLAGS_YAW_VALID
        )


@pytest.mark.parametrize(("flock", "counts"), [(16, [8, 7]), (20, [8, 8, 3]), (9, [8]),
                                               (10, [8, 1])])  # fmt: skip
def test_neighbor_list_splits_into_parts_of_eight(flock, counts):
    sysids = list(range(1, flock + 1))
    _, rx = fly(sysids, 0.3)
    for dest in (1, flock):
        frames = frames_of(rx, dest)
        last_seq = max(frames)
        parts = sorted(frames[last_seq], key=lambda m: m.part_index)
        assert [m.count for m in parts] == counts
        assert [m.part_index for m in parts] == list(range(len(counts)))
        assert {m.part_count for m in parts} == {len(counts)}
        assert len({m.time_usec for m in parts}) == 1
        listed = [s for m in parts for s in m.sysid[: m.count]]
        assert sorted(listed) == [s for s in sysids if s != dest]


def test_a_lone_vehicle_gets_empty_frames_so_seq_keeps_counting():
    _, rx = fly([5], 0.5)
    msgs = [m for _, m in rx.of(5, "US_NEIGHBOR_LIST")]
    # 15 frames in 0.5 s, but at t = 0 the relay has not seen vehicle 5 yet (its first capture
    # arrives 6.5 ms later) and serves only vehicles it has seen.
    assert len(msgs) == 14
    assert all((m.count, m.part_index, m.part_count) == (0, 0, 1) for m in msgs)
    assert [m.seq for m in msgs] == list(range(14))


def test_configured_destination_without_markers_still_gets_neighbours():
    _, rx = fly([1, 2], 0.5, RelayConfig(destinations=(1, 2, 9)))
    assert rx.of(9, "ATT_POS_MOCAP") == []
    _, m = rx.of(9, "US_NEIGHBOR_LIST")[-1]
    assert sorted(m.sysid[: m.count]) == [1, 2]


def test_link_loss_fraction_and_seq_gaps():
    relay, rx = fly([1, 2, 3, 4, 5], 10.0, RelayConfig(link_loss=0.3), tick_us=2500)
    stats = relay.stats
    made = stats.poses + stats.neighbor_messages
    # About 6500 messages: binomial standard deviation 0.0057.
    assert stats.lost / made == pytest.approx(0.3, abs=0.02)
    assert stats.delivered == made - stats.lost == sum(len(v) for v in rx.messages.values())
    for dest in range(1, 6):
        seqs = [m.seq for _, m in rx.of(dest, "US_NEIGHBOR_LIST")]
        assert seqs == sorted(seqs)
        # Every frame is one message here, so the gaps count exactly the frames lost.
        missing = (seqs[-1] - seqs[0] + 1) - len(seqs)
        assert missing / (seqs[-1] + 1) == pytest.approx(0.3, abs=0.06)
        assert max(np.diff(seqs)) > 1
    # Each vehicle's link has its own MAVLink packet sequence (from 0): its gaps, leading ones
    # included, add up to the losses — all but those after a vehicle's last delivered packet
    # (a run of losses at p = 0.3: a handful at most over five vehicles).
    gaps = 0
    for dest in range(1, 6):
        packet_seqs = np.array([m.get_seq() for _, m in rx.messages[dest]])
        gaps += int(packet_seqs[0]) + int(np.sum((np.diff(packet_seqs) - 1) % 256))
    assert 0 <= stats.lost - gaps <= 10


def test_packet_seq_counts_up_per_vehicle_without_loss():
    _, rx = fly([1, 2, 3], 1.0)
    for dest in (1, 2, 3):
        packet_seqs = [m.get_seq() for _, m in rx.messages[dest]]
        assert packet_seqs == [k % 256 for k in range(len(packet_seqs))]


def test_seq_wraps_at_65536():
    relay = TrackingRelay(ReplayMocap.from_samples([]), RelayConfig(destinations=(1,)), seed=0)
    rx = Receiver()
    period_us = 1_000_000 / 30.0
    sent = 0
    for k in range(65_540):
        t = math.ceil(k * period_us)
        packets = relay.tick(t)
        sent += len(packets)
        if k >= 65_534:  # parse only the end: parsing every frame would take seconds
            rx.take(t, packets)
    assert sent == 65_540
    assert [m.seq for _, m in rx.of(1, "US_NEIGHBOR_LIST")] == [65_534, 65_535, 0, 1, 2, 3]


def test_link_delay_queues_packets_in_time_and_order():
    cfg = RelayConfig(link_delay_ms=20.0, link_jitter_ms=5.0)
    relay, rx = fly([1, 2], 1.0, cfg)
    poses = rx.of(1, "ATT_POS_MOCAP")
    lags = [t - m.time_usec for t, m in poses]
    assert min(lags) >= 6500 + 20_000  # capture latency plus link delay
    assert max(lags) <= 6500 + 8334 + 20_000 + 5000 + 1000  # plus period, jitter, one tick
    seqs = [m.seq for _, m in rx.of(1, "US_NEIGHBOR_LIST")]
    assert seqs == list(range(len(seqs)))  # jitter does not reorder a vehicle's packets
    assert relay.stats.delivered < relay.stats.poses + relay.stats.neighbor_messages  # in flight


def test_coasting_then_dropped_when_markers_are_lost():
    samples = []
    for k in range(60):  # vehicle 2 seen for 0.5 s at 120 Hz, vehicle 1 all along
        t = round(k * 1e6 / 120)
        samples.append(MocapSample(1, t, [0.0, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0]))
        if t <= 500_000:
            samples.append(MocapSample(2, t, [1.0 + 0.5 * t * 1e-6, 0.0, -1.0], [1.0, 0, 0, 0]))
    relay = TrackingRelay(ReplayMocap.from_samples(samples), RelayConfig(coast_max_s=0.3), seed=0)
    rx = Receiver()
    for k in range(1000):
        rx.take(k * 1000, relay.tick(k * 1000))
    coasting = [
        (t, m) for t, m in rx.of(1, "US_NEIGHBOR_LIST")
        if m.count and m.flags[0] & mavlink.US_NEIGHBOR_FLAGS_COASTING
    ]  # fmt: skip
    assert coasting, "the lost vehicle coasts"
    for t, m in coasting:
        assert not m.flags[0] & mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID
        # Extrapolated on the filtered velocity (0.5 m/s north) from the last capture.
        assert m.x[0] == pytest.approx(1.0 + 0.5 * t * 1e-6, abs=0.01)
        assert m.age[0] > 40
    last_listed = max(t for t, m in rx.of(1, "US_NEIGHBOR_LIST") if m.count)
    assert 500_000 + 250_000 < last_listed <= 500_000 + 300_000 + 34_000
    assert rx.of(1, "US_NEIGHBOR_LIST")[-1][1].count == 0


def test_bad_relay_config_and_time_going_back():
    with pytest.raises(ValueError, match="link_loss"):
        RelayConfig(link_loss=1.2)
    with pytest.raises(ValueError, match="destinations"):
        RelayConfig(destinations=(251,))
    with pytest.raises(ValueError, match="coast_max_s"):
        RelayConfig(fresh_age_s=1.0, coast_max_s=0.5)
    relay = TrackingRelay(ReplayMocap.from_samples([]), RelayConfig(), seed=0)
    relay.tick(np.int64(1000))  # numpy integers are times too
    with pytest.raises(ValueError, match="before"):
        relay.tick(999)
    with pytest.raises(ValueError, match="integer"):
        relay.tick(2000.0)  # a float time is a unit mistake


class FakeSocket:
    def __init__(self, fail_for: set[tuple[str, int]] = frozenset()) -> None:
        self.sent: list[tuple[bytes, tuple[str, int]]] = []
        self.fail_for = fail_for
        self.closed = False

    def sendto(self, data: bytes, address: tuple[str, int], /) -> int:
        if address in self.fail_for:
            raise ConnectionRefusedError(address)
        self.sent.append((data, address))
        return len(data)

    def close(self) -> None:
        self.closed = True


def test_service_sends_to_each_vehicle_address_on_the_injected_clock():
    mocap = SimulatedMocap(EXACT_MOCAP, seed=3)
    now = {"t_us": 0}
    sock = FakeSocket(fail_for={("10.0.0.3", 14563)})
    dests = {1: ("127.0.0.1", 14561), 2: ("127.0.0.1", 14562), 3: ("10.0.0.3", 14563)}
    service = RelayService(mocap, dests, lambda: now["t_us"], RelayConfig(), seed=0, sock=sock)
    for k in range(500):
        now["t_us"] = k * 2000
        mocap.observe(now["t_us"], {i: line_truth(i, now["t_us"]) for i in (1, 2, 3)})
        service.step()
    by_addr = Counter(addr for _, addr in sock.sent)
    assert set(by_addr) == {("127.0.0.1", 14561), ("127.0.0.1", 14562)}
    assert service.send_errors > 0 and service.sent == len(sock.sent)
    parser = dialect.codec(1, 1)
    kinds = Counter(parser.parse_buffer(d)[0].get_type() for d, a in sock.sent if a[1] == 14561)
    assert kinds["ATT_POS_MOCAP"] == pytest.approx(100, abs=1)
    assert kinds["US_NEIGHBOR_LIST"] == 30
    service.close()
    assert sock.closed


def test_service_rejects_bad_destinations():
    src = ReplayMocap.from_samples([])
    with pytest.raises(ValueError, match="at least one"):
        RelayService(src, {}, lambda: 0, sock=FakeSocket())
    with pytest.raises(ValueError, match="host, port"):
        RelayService(src, {1: ("127.0.0.1", 0)}, lambda: 0, sock=FakeSocket())
    with pytest.raises(ValueError, match=r"1\.\.250"):
        RelayService(src, {255: ("127.0.0.1", 14550)}, lambda: 0, sock=FakeSocket())


def test_same_seed_same_bytes():
    cfg = RelayConfig(link_loss=0.2, link_jitter_ms=3.0)
    mocap_cfg = replace(EXACT_MOCAP, pos_sigma_m=0.001, dropout_prob=0.01)
    a = fly([1, 2, 3], 0.5, cfg, mocap_cfg=mocap_cfg)[1]
    b = fly([1, 2, 3], 0.5, cfg, mocap_cfg=mocap_cfg)[1]
    for dest in (1, 2, 3):
        assert [m.get_msgbuf() for _, m in a.messages[dest]] == [
            m.get_msgbuf() for _, m in b.messages[dest]
        ]


def test_velocity_filter_noise_on_still_vehicles_matches_its_design():
    """Still vehicles seen with 1 mm white noise at 120 Hz: the first-order filter on finite
    differences gives sigma_v = sigma_p * alpha / dt * sqrt(2 / (2 - alpha)) with
    alpha = 1 - exp(-dt / tau) (the filtered MA(1) difference), about 1.9 cm/s for tau = 50 ms."""
    rng = np.random.default_rng(12)
    sigma_m, dt_us = 0.001, 8333
    samples = []
    for k in range(120 * 40):
        for sysid in (1, 2, 3):
            p = np.array([float(sysid), 0.0, -1.0]) + rng.normal(0.0, sigma_m, 3)
            samples.append(MocapSample(sysid, k * dt_us, p, np.array([1.0, 0.0, 0.0, 0.0])))
    relay = TrackingRelay(ReplayMocap.from_samples(samples), RelayConfig(), seed=0)
    rx = Receiver()
    for k in range(40_000):
        rx.take(k * 1000, relay.tick(k * 1000))
    v = np.array(
        [[m.vx[i], m.vy[i], m.vz[i]] for t, m in rx.of(1, "US_NEIGHBOR_LIST") if t > 1_000_000
         for i in range(m.count)]
    )  # fmt: skip
    dt_s = dt_us * 1e-6
    alpha = 1.0 - math.exp(-dt_s / RelayConfig().velocity_tau_s)
    expected = sigma_m * alpha / dt_s * math.sqrt(2.0 / (2.0 - alpha))
    assert len(v) > 2000
    np.testing.assert_allclose(np.std(v, axis=0), expected, rtol=0.1)
    np.testing.assert_allclose(np.mean(v, axis=0), 0.0, atol=0.003)
