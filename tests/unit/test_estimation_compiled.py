"""The compiled filter cores against the numpy forms and filterpy's stock UKF: the same state,
covariance and innovations (to 1e-9) after every call, on synthetic flights with outliers and
several updates between predictions and on a recorded SITL flight; the numpy fallback taken and
reported when numba is missing; the core changed in flight through EKF_FORM."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter, compiled
from autopilot.estimation.cores import KIND_NAMES, merwe_weights
from autopilot.hal.frames import SensorFrame
from autopilot.nav_state import NavState
from autopilot.params import ParamError, ParamRegistry
from autopilot.vehicle import Vehicle, VehicleConfig
from dialect import mavlink
from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import quat_to_rotmat
from sitl.estimator_eval.recording import FlightRecord, record_flights
from sitl.estimator_eval.replay import replay
from tests.contract.harness import Gcs, contract_core
from tests.unit.test_ukf import GYRO_BIAS_RADPS, MAG_REF_NED_GAUSS, Sensors, Truth, fly, make_truth

pytestmark = pytest.mark.unit

FORMS = ["ukf", "srukf", "ekf"]
RTOL = 1e-9
# The EKF's Jacobians are central differences with a 1e-6 step: rounding differences of 1e-16
# between two implementations of its model come out of them 1e6 times larger (measured: 1.1e-6
# of 1-sigma at worst, in the first updates after alignment; 3e-8 after; the UKFs 3e-11).
TOLERANCE = {"ukf": RTOL, "srukf": RTOL, "ekf": 1e-5}
needs_numba = pytest.mark.skipif(
    not compiled.compiler_status().available, reason=compiled.compiler_status().detail
)


def assert_same_estimate(a: NavigationFilter, b: NavigationFilter, rtol: float = RTOL) -> None:
    """State to rtol 1e-9; covariance entries to 1e-9 of sqrt(P_ii P_jj) (scale-free: the
    covariance spans 1e-7 m^2 to 1e-1 (m/s^2)^2); the reference attitude; the last innovation of
    every kind (y to rtol 1e-9, S as P, same gate decision and count)."""
    assert a.aligned == b.aligned
    if not a.aligned:
        return
    _assert_same_state(a.state, b.state, a.covariance, rtol)
    _assert_same_covariance(a.covariance, b.covariance, rtol)
    np.testing.assert_allclose(b.nav_state().q_ned_frd, a.nav_state().q_ned_frd, atol=rtol)
    for kind in KIND_NAMES:
        ia, ib = a.innovation(kind), b.innovation(kind)
        assert (ia is None) == (ib is None), kind
        if ia is not None and ib is not None:
            assert (ia.fused, ia.count) == (ib.fused, ib.count), kind
            _assert_same_state(ia.y, ib.y, ia.s, rtol)
            _assert_same_covariance(ia.s, ib.s, rtol)


def _assert_same_state(a: np.ndarray, b: np.ndarray, cov: np.ndarray, rtol: float) -> None:
    """|b_i - a_i| <= rtol * max(|a_i|, sigma_i): relative, and for values near zero (biases,
    innovations) relative to their 1-sigma."""
    scale = np.maximum(np.abs(a), np.sqrt(np.diag(cov)))
    worst = float(np.max(np.abs(b - a) / scale))
    assert worst <= rtol, f"states differ by {worst:.2e} (relative, or of 1-sigma)"


def _assert_same_covariance(a: np.ndarray, b: np.ndarray, rtol: float) -> None:
    scale = np.sqrt(np.outer(np.diag(a), np.diag(a)))
    worst = float(np.max(np.abs(b - a) / scale))
    assert worst <= rtol, f"covariances differ by {worst:.2e} of sqrt(P_ii P_jj)"


class Lockstep:
    """A filter for tests/unit/test_ukf.fly that feeds every call to several filters and checks
    after each call that they all agree with the first (assert_same_estimate)."""

    def __init__(self, *filters: NavigationFilter, rtol: float = RTOL) -> None:
        self.filters = filters
        self.rtol = rtol
        self.checks = 0

    @property
    def aligned(self) -> bool:
        return self.filters[0].aligned

    def _call(self, name: str, *args: object) -> object:
        results = [getattr(f, name)(*args) for f in self.filters]
        assert all(r == results[0] for r in results), (name, results)
        for other in self.filters[1:]:
            assert_same_estimate(self.filters[0], other, self.rtol)
        self.checks += 1
        return results[0]

    def predict(self, *args: object) -> None:
        self._call("predict", *args)

    def update_mocap(self, *args: object) -> object:
        return self._call("update_mocap", *args)

    def update_mag(self, *args: object) -> object:
        return self._call("update_mag", *args)

    def update_sonar(self, *args: object) -> object:
        return self._call("update_sonar", *args)

    def nav_state(self) -> NavState:
        return self.filters[0].nav_state()


def _pair(form: str) -> tuple[NavigationFilter, NavigationFilter]:
    """The numpy and the compiled filter of form."""
    return (
        NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form=form, compiled=False),
        NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form=form, compiled=True),
    )


@pytest.fixture(scope="module")
def manoeuvre() -> Truth:
    return make_truth(12.0, manoeuvre=True)


@needs_numba
@pytest.mark.parametrize("form", FORMS)
def test_compiled_core_agrees_with_numpy_over_a_long_run_with_outliers(
    manoeuvre: Truth, form: str
) -> None:
    """12 s of manoeuvre, mocap with a 20-sigma outlier every 37 samples (gated out), then 12 s
    on the magnetometer and sonar alone: checked after every one of ~5000 calls."""
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS, accel_bias_mps2=np.array([0.1, -0.1, 0.05]))
    lockstep = Lockstep(*_pair(form), rtol=TOLERANCE[form])
    _, _, counts = fly(manoeuvre, sensors, seed=41, nav_filter=lockstep, outlier_every=37)  # type: ignore[arg-type]
    assert counts["outliers"] > 15 and lockstep.checks > 2500
    numpy_nf = lockstep.filters[0]
    assert numpy_nf.nav_state().health.mocap_rejected >= counts["outliers"]
    no_mocap = Lockstep(*_pair(form), rtol=TOLERANCE[form])
    _, _, counts = fly(manoeuvre, sensors, seed=42, nav_filter=no_mocap, with_mocap=False)  # type: ignore[arg-type]
    assert counts["mag"] > 300 and counts["sonar"] > 50


@needs_numba
@pytest.mark.parametrize("form", FORMS)
def test_several_updates_between_predictions_agree_and_keep_p_spd(
    manoeuvre: Truth, form: str
) -> None:
    rng = np.random.default_rng(43)
    lockstep = Lockstep(*_pair(form), rtol=TOLERANCE[form])
    for k, t_us in enumerate(manoeuvre.t_us[:400]):
        t = int(t_us)
        lockstep.predict(t, manoeuvre.gyro[k], manoeuvre.accel[k])
        q_true, pos = manoeuvre.q[k], manoeuvre.pos[k]
        lockstep.update_mocap(t, pos + rng.normal(0, 1e-3, 3), q_true)
        lockstep.update_mag(t, quat_to_rotmat(q_true).T @ MAG_REF_NED_GAUSS)
        lockstep.update_sonar(t, -pos[2] / quat_to_rotmat(q_true)[2, 2] + rng.normal(0, 0.02))
        lockstep.update_mocap(t, pos + rng.normal(0, 1e-3, 3), q_true)
        p = lockstep.filters[1].covariance
        if lockstep.aligned:
            np.testing.assert_allclose(p, p.T, rtol=0.0, atol=1e-15 * np.abs(p).max())
            assert np.linalg.eigvalsh(0.5 * (p + p.T)).min() > 0.0


@needs_numba
@pytest.mark.parametrize("form", ["ukf", "srukf"])
def test_compiled_unscented_cores_agree_with_filterpys_stock_ukf(
    manoeuvre: Truth, form: str
) -> None:
    """filterpy's UnscentedKalmanFilter, unmodified, with per-point functions: the reference."""
    reference = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), reference=True)
    fast = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), form=form, compiled=True)
    short = Truth(
        *(getattr(manoeuvre, f)[:260] for f in ("t_us", "pos", "vel", "q", "gyro", "accel"))
    )
    lockstep = Lockstep(reference, fast)
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    fly(short, sensors, seed=44, nav_filter=lockstep)  # type: ignore[arg-type]
    assert reference.aligned and lockstep.checks > 400


@pytest.fixture(scope="module")
def recorded() -> FlightRecord:
    """A seeded SITL flight (JSBSim airframe, sensor models, mocap with its latency)."""
    return record_flights(1, 8.0, "mpu6000", seed=45)


def _snapshots(record: FlightRecord, form: str, **kw: object) -> list[tuple]:
    """Per frame: state, covariance, q, and every kind's last innovation (y, S, fused, count)."""
    out: list[tuple] = []

    def observe(_k: int, nf: NavigationFilter) -> None:
        innovations = []
        for kind in KIND_NAMES:
            i = nf.innovation(kind)
            innovations.append(None if i is None else (i.y, i.s, i.fused, i.count))
        out.append((nf.aligned, nf.state, nf.covariance, nf.nav_state().q_ned_frd, innovations))

    replay(record, 0, form=form, observe=observe, **kw)  # type: ignore[arg-type]
    return out


@needs_numba
@pytest.mark.parametrize("form", FORMS)
def test_compiled_and_numpy_agree_on_a_recorded_flight(recorded: FlightRecord, form: str) -> None:
    numpy_run = _snapshots(recorded, form, compiled=False)
    compiled_run = _snapshots(recorded, form, compiled=True)
    assert sum(s[0] for s in numpy_run) > 500  # aligned frames
    rtol = TOLERANCE[form]
    for a, b in zip(numpy_run, compiled_run, strict=True):
        assert a[0] == b[0]
        if not a[0]:
            continue
        _assert_same_state(a[1], b[1], a[2], rtol)
        _assert_same_covariance(a[2], b[2], rtol)
        np.testing.assert_allclose(b[3], a[3], atol=rtol)
        for ia, ib in zip(a[4], b[4], strict=True):
            assert (ia is None) == (ib is None)
            if ia is not None and ib is not None:
                assert ia[2:] == ib[2:]
                _assert_same_state(ia[0], ib[0], ia[1], rtol)
                _assert_same_covariance(ia[1], ib[1], rtol)


@needs_numba
def test_the_core_follows_ekf_form_and_keeps_its_estimate(manoeuvre: Truth) -> None:
    """EKF_FORM changed in flight: the next sample runs the new core from the same (x, P, q_ref)
    (so UKF -> square-root UKF agrees with a UKF that never changed, to rounding), and the
    filter says so in an event."""
    registry = ParamRegistry(ESTIMATION_PARAMS)
    switching = NavigationFilter(registry)
    steady = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS))
    assert switching.form == "ukf" and switching.core.compiled
    lockstep = Lockstep(steady, switching)
    sensors = Sensors(gyro_bias_radps=GYRO_BIAS_RADPS)
    head = Truth(
        *(getattr(manoeuvre, f)[:300] for f in ("t_us", "pos", "vel", "q", "gyro", "accel"))
    )
    fly(head, sensors, seed=46, nav_filter=lockstep)  # type: ignore[arg-type]
    first = switching.take_events()
    assert [e.text for e in first] == [f"EKF: UKF compiled ({compiled.compiler_status().detail})"]
    before = (switching.state, switching.covariance)
    registry.set("EKF_FORM", 1.0)
    tail = Truth(
        *(getattr(manoeuvre, f)[300:600] for f in ("t_us", "pos", "vel", "q", "gyro", "accel"))
    )
    t0 = int(tail.t_us[0])
    switching.predict(t0, tail.gyro[0], tail.accel[0])
    steady.predict(t0, tail.gyro[0], tail.accel[0])
    assert switching.form == "srukf"
    assert_same_estimate(steady, switching)
    assert not np.array_equal(before[1], switching.covariance)  # it did predict
    [event] = switching.take_events()
    assert event.text.startswith("EKF: SRUKF compiled") and event.t_us == t0
    with pytest.raises(ParamError):
        registry.set("EKF_FORM", 3.0)
    assert switching.form == "srukf"


@pytest.fixture
def no_numba(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """This process as if numba were not installed: `import numba` fails, kernels not loaded."""
    monkeypatch.setitem(sys.modules, "numba", None)  # a None entry makes the import raise
    monkeypatch.delitem(sys.modules, "autopilot.estimation.kernels", raising=False)
    compiled._load.cache_clear()
    yield
    compiled._load.cache_clear()


def test_without_numba_the_numpy_core_flies_and_says_so(no_numba: None) -> None:
    status = compiled.compiler_status()
    assert not status.available and status.detail == "numba not installed"
    nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS))
    assert not nf.core.compiled and nf.implementation == "UKF numpy (numba not installed)"
    nf.predict(1_000, np.zeros(3), np.array([0.0, 0.0, -STANDARD_GRAVITY_MPS2]))
    [event] = nf.take_events()
    assert event.text == "EKF: UKF numpy (numba not installed)" and event.t_us == 1_000
    with pytest.raises(RuntimeError, match="numba not installed"):
        NavigationFilter(ParamRegistry(ESTIMATION_PARAMS), compiled=True)


def test_without_numba_the_vehicle_reports_the_fallback_in_a_statustext(no_numba: None) -> None:
    vehicle = Vehicle(VehicleConfig(sysid=1), contract_core())
    gcs = Gcs(vehicle)
    vehicle.step(SensorFrame(10_000, 1, np.zeros(3), np.array([0.0, 0.0, -STANDARD_GRAVITY_MPS2])))
    said: list[Any] = [m for m in gcs.collect() if m.get_type() == "STATUSTEXT"]
    told = [m for m in said if m.text == "EKF: UKF numpy (numba not installed)"]
    assert [m.severity for m in told] == [mavlink.MAV_SEVERITY_NOTICE]
    assert vehicle.estimator.implementation == "UKF numpy (numba not installed)"
    assert any(e.text.startswith("EKF: UKF numpy") for e in vehicle.events)


@pytest.mark.parametrize(("alpha", "beta", "kappa"), [(1.0, 2.0, 0.0), (0.5, 2.0, 1.0)])
def test_merwe_weights_are_filterpys(alpha: float, beta: float, kappa: float) -> None:
    from filterpy.kalman import MerweScaledSigmaPoints

    points = MerweScaledSigmaPoints(15, alpha=alpha, beta=beta, kappa=kappa)
    ours = merwe_weights(15, alpha, beta, kappa)
    np.testing.assert_allclose(ours.wm, points.Wm, rtol=1e-15)
    np.testing.assert_allclose(ours.wc, points.Wc, rtol=1e-15)
    lambda_ = alpha**2 * (15 + kappa) - 15
    assert ours.spread == pytest.approx(np.sqrt(15 + lambda_), rel=1e-15)


def test_a_compiled_autopilot_does_not_import_filterpy() -> None:
    """filterpy (with scipy.stats and matplotlib) is the numpy forms' and the reference's; the
    compiled cores need numpy and numba only (measured: 2 s and ~70 MB of a vehicle's start)."""
    code = (
        "import sys\n"
        "from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter\n"
        "from autopilot.params import ParamRegistry\n"
        "nf = NavigationFilter(ParamRegistry(ESTIMATION_PARAMS))\n"
        "print(nf.core.compiled, 'filterpy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    available = compiled.compiler_status().available
    assert out.stdout.split() == [str(available), str(not available)]
