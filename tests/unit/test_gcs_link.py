"""The GCS-link fault model and its scenario section (the proxy itself: tests/sitl)."""

from __future__ import annotations

import socket
import time

import pytest

from sitl.gcs_link import UP, GcsLinkProxy, LinkFaults, LinkModel
from sitl.scenario import ScenarioError, parse_scenario

pytestmark = pytest.mark.unit


def test_loss_rate_is_the_configured_one_and_seeded() -> None:
    model = LinkModel(LinkFaults(loss=0.3), (1, 2))
    dues = [model.due_s(float(i)) for i in range(20_000)]
    lost = sum(d is None for d in dues) / len(dues)
    assert lost == pytest.approx(0.3, abs=0.015)
    again = LinkModel(LinkFaults(loss=0.3), (1, 2))
    assert [again.due_s(float(i)) for i in range(20_000)] == dues
    other = LinkModel(LinkFaults(loss=0.3), (1, 3))
    assert [other.due_s(float(i)) for i in range(20_000)] != dues


def test_delay_and_jitter_keep_datagrams_in_order() -> None:
    model = LinkModel(LinkFaults(delay_ms=200.0, jitter_ms=50.0), (7,))
    sent = [0.001 * i for i in range(2000)]
    dues = [d for d in (model.due_s(t) for t in sent) if d is not None]
    assert len(dues) == len(sent)
    lags = [d - t for d, t in zip(dues, sent, strict=True)]
    assert min(lags) >= 0.2 - 1e-12 and max(lags) <= 0.25 + 1e-3
    assert dues == sorted(dues)  # jitter never reorders


def test_outage_drops_everything_inside_its_sim_window_only() -> None:
    model = LinkModel(LinkFaults(outages=((5.0, 8.0),)), (1,))
    assert model.due_s(4.99) is not None
    assert model.due_s(5.0) is None and model.due_s(7.99) is None
    assert model.due_s(8.0) is not None
    assert (model.passed, model.lost) == (2, 2)


@pytest.mark.parametrize(
    "faults", [{"loss": 1.0}, {"loss": -0.1}, {"delay_ms": -1.0}, {"jitter_ms": float("nan")}]
)
def test_bad_faults_are_refused(faults) -> None:
    with pytest.raises(ValueError, match="gcs_link"):
        LinkFaults(**faults)


SCENARIO = """
[gcs_link]
loss = 0.3
delay_ms = 200
[[gcs_link.vehicle]]
sysid = 2
loss = 0.5
[[vehicle]]
start_ned_m = [0.0, 0.0, 0.0]
[[vehicle]]
start_ned_m = [1.5, 0.0, 0.0]
[[vehicle]]
start_ned_m = [-1.5, 0.0, 0.0]
[[event]]
kind = "gcs_outage"
sysid = 3
start_s = 10
end_s = 12
"""


def test_scenario_gives_each_vehicle_its_link() -> None:
    faults = parse_scenario(SCENARIO).gcs_link_faults()
    assert faults[1] == LinkFaults(0.3, 200.0, 0.0, ())
    assert faults[2] == LinkFaults(0.5, 200.0, 0.0, ())  # override, delay from the default
    assert faults[3] == LinkFaults(0.3, 200.0, 0.0, ((10.0, 12.0),))
    assert parse_scenario("[[vehicle]]\n").gcs_link_faults() == {}  # no faults: no proxy


@pytest.mark.parametrize(
    "text, words",
    [
        ("[gcs_link]\nloss = 2.0\n", "gcs_link: gcs_link.loss"),
        ("[gcs_link]\nlatency = 5\n", "unknown key"),
        ("[gcs_link]\n[[gcs_link.vehicle]]\nloss = 0.1\n", "sysid"),
        ('[[event]]\nkind = "gcs_outage"\nstart_s = 3\nend_s = 1\n', "start_s < end_s"),
    ],
)
def test_bad_gcs_link_sections_name_the_field(text: str, words: str) -> None:
    with pytest.raises(ScenarioError, match=words):
        parse_scenario(text, "bad.toml")


def test_proxy_forwards_both_ways_on_simulated_time_and_drops_in_an_outage() -> None:
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for s in (vehicle, gcs):
        s.bind(("127.0.0.1", 0))
        s.settimeout(2.0)
    sim = {"t": 0.0}
    proxy = GcsLinkProxy(
        {1: LinkFaults(delay_ms=30.0, outages=((10.0, 20.0),))},
        [gcs.getsockname()[1]],
        {1: vehicle.getsockname()[1]},
        seed=5,
        sim_time_s=lambda: sim["t"],
    ).start()

    def receive_as_time_passes(sock: socket.socket) -> tuple[bytes, tuple[str, int]]:
        # The simulated clock moves in 10 ms steps until the datagram is out (the proxy may
        # take its time to read it on a loaded machine).
        sock.settimeout(0.02)
        for _ in range(500):
            sim["t"] += 0.01
            try:
                return sock.recvfrom(100)
            except TimeoutError:
                continue
        raise AssertionError("never forwarded")

    try:
        (target,) = proxy.gcs_targets(1)
        vehicle.sendto(b"up", target)
        gcs.settimeout(0.2)
        with pytest.raises(TimeoutError):  # simulated time stands still: it waits
            gcs.recvfrom(100)
        data, via = receive_as_time_passes(gcs)
        assert data == b"up" and via == target and sim["t"] >= 0.03
        gcs.sendto(b"down", via)  # the GCS answers the address it heard the vehicle from
        assert receive_as_time_passes(vehicle) == (b"down", target)
        sim["t"] = 15.0
        up = proxy.models[(1, gcs.getsockname()[1], UP)]
        vehicle.sendto(b"lost", target)
        deadline = time.monotonic() + 5.0
        while up.lost == 0 and time.monotonic() < deadline:  # read inside the outage
            time.sleep(0.01)
        assert up.lost == 1
        sim["t"] = 25.0
        gcs.settimeout(0.3)
        with pytest.raises(TimeoutError):
            gcs.recvfrom(100)
    finally:
        proxy.close()
        vehicle.close()
        gcs.close()
