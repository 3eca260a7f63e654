"""The SITL world: N JSBSim helicopters on one simulated clock, their sensors, the motion-capture
arena and its tracking relay, crash detection and the truth log.

Pure of sockets and wall clock: `sense()` gives each vehicle's sensor frame for the current
instant, `relay_packets()` what the tracking relay sends now, and `advance(actuators)` applies one
actuator frame per vehicle and steps physics to the next frame. The lockstep shells
(sitl/lockstep.py) carry these to autopilot processes or to in-process vehicles.

Fast by construction (bench/bench_world.py measures it against bare JSBSim): the vehicles'
truths travel as one (N, TRUTH_ROW_LEN) array of Airframe.truth_row() rows, which the sensor
bank, the mocap and the crash detector each take in a few numpy calls; TruthState objects are
made only when truths() is asked for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from autopilot.hal import ActuatorFrame, SensorFrame
from sitl.airframe import Airframe, truth_from_row
from sitl.crash import CrashDetector, CrashEvent
from sitl.mocap import (
    MocapConfig,
    MocapSample,
    MocapSource,
    RelayConfig,
    SimulatedMocap,
    TrackingRelay,
)
from sitl.scenario import Scenario, VehicleSpec
from sitl.sensors import SensorConfig
from sitl.sensors.bank import SensorBank
from sitl.truth import TruthState
from sitl.truth_log import TruthLogWriter
from sitl.variation import AirframeVariation

VARIATION_SPREAD = 0.03


class _DeliveredTap:
    """The mocap as the relay polls it, keeping what the latest poll delivered (harnesses that
    record the raw samples read it; the relay sends them on as MAVLink)."""

    def __init__(self, source: MocapSource) -> None:
        self.source = source
        self.delivered: list[MocapSample] = []

    def poll(self, t_us: int) -> list[MocapSample]:
        self.delivered = self.source.poll(t_us)
        return self.delivered


@dataclass
class SimVehicle:
    spec: VehicleSpec
    airframe: Airframe
    variation: AirframeVariation
    actuators: ActuatorFrame
    crashed: CrashEvent | None = None


class World:
    """mocap_feed: wraps the simulated mocap for the relay (the NatNet path in the loop, see
    sitl.mocap.client.NatNetLoop); None: the relay reads the simulated mocap itself."""

    def __init__(
        self,
        scenario: Scenario,
        log_dir: Path | None = None,
        mocap_feed: Callable[[SimulatedMocap], MocapSource] | None = None,
    ) -> None:
        self.scenario = scenario
        self.frame = 0
        self.vehicles: dict[int, SimVehicle] = {}
        sensor_seeds = []
        sensor_config = SensorConfig.preset(scenario.sensor_preset)
        sensor_config = replace(
            sensor_config, battery=replace(sensor_config.battery, initial_soc=scenario.battery_soc)
        )
        for spec in scenario.vehicles:
            seed = spec.variation_seed
            if seed is None:
                seed = scenario.seed * 1000 + spec.sysid
            variation = (
                AirframeVariation()
                if spec.nominal
                else AirframeVariation.sample(seed, VARIATION_SPREAD)
            )
            airframe = Airframe(
                spec.airframe,
                variation=variation,
                pos_ned_m=spec.start_ned_m,
                yaw_rad=math.radians(spec.yaw_deg),
                physics_hz=scenario.physics_hz,
                wind_ned_mps=scenario.wind_ned_mps,
                turbulence=scenario.turbulence,
            )
            sensor_seeds.append(seed + 1)
            self.vehicles[spec.sysid] = SimVehicle(
                spec, airframe, variation, ActuatorFrame(airframe.t_us)
            )
        # Vehicle order everywhere below: the scenario's (the order of self.vehicles).
        self._ids = tuple(self.vehicles)
        self._airframes = [v.airframe for v in self.vehicles.values()]
        # Every vehicle's sensors, seeded per vehicle as a SensorSuite(config, seed + 1) would be.
        self.sensors = SensorBank(sensor_config, sensor_seeds, scenario.frame_hz)
        # The mocap and the relay take vehicles in sysid order.
        self._by_sysid = np.argsort(np.array(self._ids), kind="stable").tolist()
        self._sorted_ids = tuple(sorted(self._ids))
        volume = MocapConfig(
            volume_radius_m=scenario.arena_radius_m, volume_height_m=scenario.arena_height_m
        )
        self.mocap = SimulatedMocap(volume, seed=scenario.seed + 7)
        # What the relay reads: the simulated mocap, or a feed around it (e.g. NatNet).
        self.mocap_source = self.mocap if mocap_feed is None else mocap_feed(self.mocap)
        self._mocap_tap = _DeliveredTap(self.mocap_source)
        self.relay = TrackingRelay(
            self._mocap_tap,
            RelayConfig(
                link_loss=scenario.link_loss,
                link_delay_ms=scenario.link_delay_ms,
                neighbor_loss=scenario.neighbor_loss,
                neighbor_delay_ms=scenario.neighbor_delay_ms,
            ),
            seed=scenario.seed + 11,
        )
        self.crashes = CrashDetector(
            arena_radius_m=scenario.arena_radius_m, arena_height_m=scenario.arena_height_m
        )
        self._rows = self._truth_rows()
        self._truths: dict[int, TruthState] | None = None
        self.log: TruthLogWriter | None = None
        if log_dir is not None:
            self.log = TruthLogWriter(log_dir, self._log_header())
            self.log.event({"t_us": 0, "event": "start", "scenario": scenario.name})

    def _log_header(self) -> dict[str, object]:
        s = self.scenario
        return {
            "physics_hz": s.physics_hz,
            "frame_hz": s.frame_hz,
            "scenario": s.name,
            "seed": s.seed,
            "vehicles": {
                str(i): {"airframe": v.spec.airframe, "variation": asdict(v.variation)}
                for i, v in self.vehicles.items()
            },
        }

    @property
    def t_us(self) -> int:
        return self._airframes[0].t_us

    @property
    def frame_dt_us(self) -> int:
        return round(1e6 / self.scenario.frame_hz)

    def _truth_rows(self) -> np.ndarray:
        """Every vehicle's Airframe.truth_row() now, shape (N, TRUTH_ROW_LEN), read-only."""
        rows = np.array([a.truth_values() for a in self._airframes])
        rows.flags.writeable = False
        return rows

    def truths(self) -> Mapping[int, TruthState]:
        if self._truths is None:
            t_us = self.t_us
            self._truths = {
                i: truth_from_row(t_us, row) for i, row in zip(self._ids, self._rows, strict=True)
            }
        return self._truths

    def sense(self) -> dict[int, SensorFrame]:
        """Every vehicle's sensor frame at the current instant."""
        frames = self.sensors.sample(self._rows, self.t_us, self.frame)
        return dict(zip(self._ids, frames, strict=True))

    @property
    def mocap_delivered(self) -> list[MocapSample]:
        """The mocap samples the relay received at its latest tick (relay_packets()), oldest
        capture first: what the tracking system delivered by then."""
        return self._mocap_tap.delivered

    def relay_packets(self) -> list[tuple[int, bytes]]:
        """(sysid, MAVLink bytes) the tracking relay sends now; send them before the HAL frames
        of this instant so that a vehicle sees them first (deterministic runs)."""
        t_us = self.t_us
        silent = self._events_now("mocap_blackout", t_us)
        packets = self.relay.tick(t_us)
        return [p for p in packets if p[0] not in silent] if silent else packets

    def _events_now(self, kind: str, t_us: int) -> frozenset[int]:
        """The vehicles a scenario event of this kind acts on at t_us."""
        t_s = t_us / 1e6
        return frozenset(
            e.sysid for e in self.scenario.events if e.kind == kind and e.start_s <= t_s < e.end_s
        )

    def advance(self, actuators: Mapping[int, ActuatorFrame]) -> list[CrashEvent]:
        """Apply one actuator frame per vehicle and step physics to the next HAL frame."""
        missing = set(self.vehicles) - set(actuators)
        if missing:
            raise ValueError(f"no actuator frame for vehicle(s) {sorted(missing)}")
        for sysid, v in self.vehicles.items():
            act = actuators[sysid]
            if v.crashed is not None:
                act = ActuatorFrame(act.t_us)  # a crashed helicopter stays stopped
            v.actuators = act
            v.airframe.set_actuators(act)
        if self.log is not None:
            self.log.record_rows(
                self.t_us, self._ids, self._rows, [v.actuators for v in self.vehicles.values()]
            )
        # The mocap's capture instants within this frame (after which physics steps).
        t0_us, dt_us = self.t_us, self.physics_dt_us
        period_us = self.mocap.period_us
        steps = self.scenario.physics_per_frame
        captures = [k for k in range(1, steps + 1) if (t0_us + k * dt_us) % period_us < dt_us]
        # Vehicles do not interact through physics, so each one takes the whole frame's steps in
        # a row (its JSBSim state stays in the CPU caches), its pose noted at the captures.
        poses = np.empty((len(captures), len(self._by_sysid), 7))
        for j, i in enumerate(self._by_sysid):
            a = self._airframes[i]
            done = 0
            for c, k in enumerate(captures):
                a.step(k - done)
                done = k
                poses[c, j] = a.pose_row()
            a.step(steps - done)
        for c, k in enumerate(captures):
            self.mocap.occluded = self._events_now("mocap_occlusion", t0_us + k * dt_us)
            self.mocap.observe_poses(
                t0_us + k * dt_us, self._sorted_ids, poses[c, :, 0:3], poses[c, :, 3:7]
            )
        self.frame += 1
        self._rows = self._truth_rows()
        self._truths = None
        events = self.crashes.check_rows(self.t_us, self._ids, self._rows)
        for e in events:
            self.vehicles[e.sysid].crashed = e
            if self.log is not None:
                self.log.event(e.as_dict())
        return events

    @property
    def physics_dt_us(self) -> int:
        return round(1e6 / self.scenario.physics_hz)

    def close(self, reason: str = "end") -> None:
        if self.log is not None:
            self.log.event({"t_us": self.t_us, "event": "end", "reason": reason})
            self.log.close()
            self.log = None
