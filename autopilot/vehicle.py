"""The vehicle step API: one helicopter's autopilot as a pure object, no sockets, no clock.

    vehicle = Vehicle(VehicleConfig(sysid=1))
    vehicle.receive_mavlink(datagram, peer)       # any time, from any peer
    act = vehicle.step(sensor_frame)              # the vehicle clock is sensor_frame.t_us
    for peer, data in vehicle.take_outgoing():    # peer None: every link
        ...

Used in-process by the SITL world for batch runs and by autopilot/runtime.py, the process shell.
step(): estimator predict (+ mag / sonar / mocap updates) -> commander.step -> controller ->
mixer -> actuators, then the telemetry due at this t_us. Telemetry rates and every timeout run
on the vehicle clock, so SITL runs behave the same at any speed-up. The vehicle starts no thread
and writes no file: what it did in a step is `last_step` (autopilot.step_record), which a shell
records in its flight log.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from autopilot.commander_api import CommanderApi, Event, FlockOffset, RebootRequest, Severity
from autopilot.control import MIXER_PARAMS, ControlChain, Controller, make_mixer
from autopilot.control.mixers import airframe as airframe_of
from autopilot.guidance.neighbors import NeighborTable
from autopilot.hal.frames import ActuatorFrame, SensorFrame
from autopilot.mavlink.endpoint import MavlinkEndpoint
from autopilot.mavlink.signing import (
    SigningKey,
    load_signing_key,
    save_signing_key,
    signing_key_path,
)
from autopilot.mavlink.telemetry import TELEMETRY_PARAMS, SensorHealth, TelemetryView
from autopilot.nav_state import NavState
from autopilot.params import ParamRegistry, ParamSpec
from autopilot.step_record import StepRecord
from flightcore.finite import all_finite
from flightcore.geodesy import GeodeticOrigin

# A default in Zurich. Any fixed origin works: missions in lat/lon only need the GCS and the vehicle
# to agree on it (GPS_GLOBAL_ORIGIN tells the GCS; --origin or SET_GPS_GLOBAL_ORIGIN change it).
DEFAULT_ORIGIN = GeodeticOrigin(47.3769, 8.5417, 408.0)
# A sensor that has not delivered for this long is reported absent / unhealthy.
SENSOR_TIMEOUT_US = 500_000
MAG_TIMEOUT_US = 1_000_000


class Estimator(Protocol):
    @property
    def aligned(self) -> bool: ...
    @property
    def implementation(self) -> str: ...  # which filter runs, and how (compiled or numpy)

    def predict(
        self, t_us: int, gyro_frd_radps: np.ndarray, accel_frd_mps2: np.ndarray
    ) -> None: ...
    def update_mag(self, t_us: int, mag_frd_gauss: np.ndarray) -> bool: ...
    def update_sonar(self, t_us: int, range_m: float) -> bool: ...
    def update_mocap(self, t_us: int, pos_ned_m: np.ndarray, q_ned_frd: np.ndarray) -> bool: ...
    def nav_state(self) -> NavState: ...
    def take_events(self) -> list[Event]: ...


@dataclass(frozen=True, slots=True)
class VehicleCore:
    """The pure core a vehicle is built of: parameter declarations and factories taking the
    registry. `default_core()` gives the flight code; tests may pass doubles. The controller's
    demands go through the mixer of the vehicle's airframe (CA_AIRFRAME), which the vehicle
    makes itself."""

    param_groups: tuple[Iterable[ParamSpec], ...]
    make_estimator: Callable[[ParamRegistry], Estimator]
    make_controller: Callable[[ParamRegistry], Controller]
    make_commander: Callable[[ParamRegistry], CommanderApi]


def default_core() -> VehicleCore:
    """The flight estimator, controller and commander."""
    from autopilot.commander import COMMANDER_PARAMS, Commander
    from autopilot.control import CONTROL_PARAMS, CascadedPid
    from autopilot.estimation import ESTIMATION_PARAMS, NavigationFilter

    return VehicleCore(
        param_groups=(
            *_groups(ESTIMATION_PARAMS),
            *_groups(CONTROL_PARAMS),
            *_groups(COMMANDER_PARAMS),
        ),
        make_estimator=NavigationFilter,
        make_controller=CascadedPid,
        make_commander=Commander,
    )


def with_controller_file(
    core: VehicleCore, path: Path, airframe: str
) -> tuple[VehicleCore, str | None]:
    """The core flying the evolved networks of a controller file (autopilot.control.neural),
    the core's own controller as their fallback; or, when the file cannot be flown on this
    airframe, the core unchanged and the reason."""
    from autopilot.control.neural import (
        ControllerFileError,
        NeuralController,
        parse_controller_file,
    )

    try:
        controller_file = parse_controller_file(Path(path).read_text(), airframe)
    except (OSError, ControllerFileError) as exc:
        return core, f"controller file {path} refused: {exc}; flying the baseline controller"

    def make_controller(params: ParamRegistry) -> Controller:
        return NeuralController(controller_file, params, core.make_controller(params))

    return dataclasses.replace(core, make_controller=make_controller), None


def _groups(declared: Iterable[Any]) -> tuple[Iterable[ParamSpec], ...]:
    """A module's PARAMS as a tuple of groups, whether it declared one group or several."""
    items = tuple(declared)
    if items and isinstance(items[0], ParamSpec):
        return (items,)
    return items


@dataclass(frozen=True, slots=True)
class VehicleConfig:
    """sysid: MAVLink system id 1..250. origin: the arena NED origin on WGS84. params_path: a
    parameter file loaded at start (if it exists) and rewritten on every accepted change; the
    MAVLink signing key is kept beside it (signing.signing_key_path). compid: the autopilot's
    component. params: (name, value) set at start after the file (e.g. CA_AIRFRAME for the
    airframe a simulator flies). signing_floor_10us: the shell's wall clock as a signing
    timestamp (10 us units since 2015), so a restarted vehicle never signs with a timestamp older
    than now; 0 where there is no wall clock (in-process runs without a shell). controller_path:
    an evolved controller file (controller.json) to fly instead of the baseline where it applies;
    one designed for another airframe than CA_AIRFRAME's is refused."""

    sysid: int
    origin: GeodeticOrigin = DEFAULT_ORIGIN
    params_path: Path | None = None
    compid: int = 1
    params: tuple[tuple[str, float], ...] = ()
    signing_floor_10us: int = 0
    controller_path: Path | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.sysid <= 250:
            raise ValueError(f"sysid {self.sysid} outside 1..250")


@dataclass(slots=True)
class _SensorTimes:
    frame_us: int | None = None
    mag_us: int | None = None
    sonar_us: int | None = None
    mocap_rx_us: int | None = None
    imu_ok: bool = False
    imu_faults: int = 0


class Vehicle:
    """One helicopter's autopilot (see the module docstring)."""

    def __init__(self, config: VehicleConfig, core: VehicleCore | None = None) -> None:
        core = core or default_core()
        self.config = config
        self.params = ParamRegistry((*core.param_groups, *MIXER_PARAMS, TELEMETRY_PARAMS))
        if config.params_path is not None and config.params_path.exists():
            self.params.load(config.params_path)
        if config.params:
            self.params.update(dict(config.params))
        self.controller_error: str | None = None  # why a controller file was refused
        if config.controller_path is not None:
            core, self.controller_error = with_controller_file(
                core, config.controller_path, airframe_of(self.params["CA_AIRFRAME"]).name
            )
            if self.controller_error:
                logging.getLogger("autopilot").error(self.controller_error)
        self.estimator = core.make_estimator(self.params)
        self.controller: Controller = core.make_controller(self.params)
        self.control = ControlChain(self.controller, make_mixer(self.params))
        self._airframe = self.params["CA_AIRFRAME"]
        self.commander = core.make_commander(self.params)
        self._key_path = (
            signing_key_path(config.params_path) if config.params_path is not None else None
        )
        self.endpoint = MavlinkEndpoint(
            config.sysid,
            self.params,
            self.commander,
            config.origin,
            compid=config.compid,
            on_params_changed=self._params_changed,
            signing_key=load_signing_key(self._key_path) if self._key_path else None,
            signing_floor_10us=config.signing_floor_10us,
            on_signing_changed=self._signing_changed,
        )
        self._times = _SensorTimes()
        self._last_act = ActuatorFrame(0)
        self._was_armed = False
        self.params_view: Mapping[str, float] = _ParamsView(self.params)
        self.events: list[Event] = []  # every estimator and commander event, for batch runs
        self.last_step: StepRecord | None = None  # what the latest step did, for the shell
        self._param_changes: list[tuple[int, str, float]] = []

    # ---------------------------------------------------------------- MAVLink side
    def receive_mavlink(self, data: bytes, peer: Hashable, trusted: bool = False) -> None:
        """One datagram (or serial read) from peer. trusted: the link may set signing keys."""
        self.endpoint.receive(data, peer, trusted=trusted)

    def take_outgoing(self) -> list[tuple[Hashable | None, bytes]]:
        """Bytes to send since the last call: (peer, data), peer None = every link."""
        return self.endpoint.take_outgoing()

    @property
    def neighbors(self) -> NeighborTable:
        return self.commander.neighbors

    @property
    def flock_offset(self) -> FlockOffset | None:
        return self.commander.status().flock_offset

    @property
    def reboot_requested(self) -> RebootRequest:
        """PREFLIGHT_REBOOT_SHUTDOWN accepted: 1 reboot, 2 shutdown (the shell acts on it)."""
        return self.commander.reboot_requested

    def _params_changed(self, name: str, value: float) -> None:
        if self.config.params_path is not None:
            self.params.save(self.config.params_path)
        self._param_changes.append((self.endpoint.now_us(), name, value))

    def _arm_control(self, t_us: int) -> list[Event]:
        """On arming: the mixer of the airframe CA_AIRFRAME names now (a change takes effect
        here, never in flight), and the control stages reset, rotors at rest. A value that
        names no airframe keeps the mixer flown so far, and says so."""
        airframe = self.params["CA_AIRFRAME"]
        warnings = []
        if airframe != self._airframe:
            try:
                self.control = ControlChain(self.controller, make_mixer(self.params))
                self._airframe = airframe
            except ValueError:
                text = f"CA_AIRFRAME {airframe:g} unknown: mixer kept"
                warnings.append(Event(t_us, Severity.WARNING, text))
        self.control.reset()
        return warnings

    def _signing_changed(self, key: SigningKey | None) -> None:
        if self._key_path is not None:
            save_signing_key(self._key_path, key)

    def close(self) -> None:
        """Keep the signing timestamp reached (a restart continues from it). The vehicle takes
        no more steps after this."""
        if self._key_path is not None and self.endpoint.signing.enabled:
            self.endpoint.signing.advance(self.endpoint.now_us())
            save_signing_key(self._key_path, self.endpoint.signing.saved())

    # ---------------------------------------------------------------- the loop
    def step(self, frame: SensorFrame) -> ActuatorFrame:
        """Advance the autopilot to frame.t_us; the actuator answer for this frame.

        Raises ValueError (and changes nothing) when the frame is not after the previous one."""
        t = int(frame.t_us)
        times = self._times
        if times.frame_us is not None and t <= times.frame_us:
            raise ValueError(
                f"HAL frame at {t} us is not after the previous one at {times.frame_us} us"
            )
        dt_s = 0.0 if times.frame_us is None else (t - times.frame_us) * 1e-6
        times.frame_us = t
        self._estimate(frame, t)
        nav = self.estimator.nav_state()
        setpoint = self.commander.step(nav, frame.battery_voltage_v, t_us=frame.t_us)
        status = self.commander.status()
        armed = status.armed and not status.terminated
        demand = None
        notes: list[Event] = []
        if armed and dt_s > 0.0:
            if not self._was_armed:
                notes = self._arm_control(t)
            act = self.control.update(setpoint, nav, dt_s)
            act = dataclasses.replace(act, t_us=t, armed=True).clipped()
            if self.control.demand is not None:
                demand = self.control.demand.row(0)
        else:
            act = ActuatorFrame(t)  # motors stopped, servos centred
        self._was_armed = armed
        self._last_act = act
        events = [*self.estimator.take_events(), *self.commander.take_events(), *notes]
        reached = self.commander.take_reached()
        self.events.extend(events)
        view = TelemetryView(
            t_us=t,
            nav=nav,
            status=status,
            frame=frame,
            actuators=act,
            sensors=self._sensor_health(t, nav, frame),
            origin=self.endpoint.origin,
            params=self.params,
            estimator_aligned=bool(self.estimator.aligned),
            **self.endpoint.view_fields(),
        )
        self.endpoint.publish(view, events, reached)
        changes, self._param_changes = tuple(self._param_changes), []
        self.last_step = StepRecord(
            t, frame, nav, setpoint, demand, act, status, tuple(events), changes
        )
        return act

    def _estimate(self, frame: SensorFrame, t: int) -> None:
        times, est = self._times, self.estimator
        try:
            est.predict(t, frame.gyro_frd_radps, frame.accel_frd_mps2)
            times.imu_ok = True
        except ValueError:
            # A non-finite IMU sample: skip it (the estimator keeps its last state) and report
            # the IMU unhealthy rather than stopping the loop.
            times.imu_ok = False
            times.imu_faults += 1
        if frame.mag_frd_gauss is not None and all_finite(np.asarray(frame.mag_frd_gauss)):
            times.mag_us = t
            est.update_mag(t, frame.mag_frd_gauss)
        if frame.sonar_range_m is not None and math.isfinite(frame.sonar_range_m):
            times.sonar_us = t
            est.update_sonar(t, frame.sonar_range_m)
        for fix in self.endpoint.take_pose_fixes():
            times.mocap_rx_us = t
            est.update_mocap(fix.fusion_time_us(t), fix.pos_ned_m, fix.q_ned_frd)

    def _sensor_health(self, t: int, nav: NavState, frame: SensorFrame) -> SensorHealth:
        times = self._times

        def recent(t_seen: int | None, timeout_us: int) -> bool:
            return t_seen is not None and t - t_seen <= timeout_us

        mag = recent(times.mag_us, MAG_TIMEOUT_US)
        sonar = recent(times.sonar_us, SENSOR_TIMEOUT_US)
        mocap = times.mocap_rx_us is not None
        h = nav.health
        return SensorHealth(
            imu_ok=times.imu_ok,
            mag_present=mag,
            mag_ok=mag and h.mag_ratio <= 1.0,
            sonar_present=times.sonar_us is not None,
            sonar_ok=sonar and h.sonar_ratio <= 1.0,
            mocap_present=mocap,
            mocap_ok=mocap and h.mocap_age_s <= SENSOR_TIMEOUT_US * 1e-6 and h.mocap_ratio <= 1.0,
            battery_present=math.isfinite(frame.battery_voltage_v),
        )


class _ParamsView(Mapping[str, float]):
    """The registry as a read-only Mapping (what the flight log's header snapshot takes)."""

    def __init__(self, registry: ParamRegistry) -> None:
        self._reg = registry

    def __getitem__(self, name: str) -> float:
        if name not in self._reg:
            raise KeyError(name)
        return self._reg[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._reg)

    def __len__(self) -> int:
        return len(self._reg)
