"""A kinematic stand-in for the vehicle, to test the commander on simulated time.

The setpoint moves a point mass: a PD law on the position setpoint (NaN axes: velocity only) with
the velocity and acceleration as feed-forward, an acceleration limit, a floor at z = 0 and
first-order yaw. The commander sees it through a NavState with a little seeded position noise.
Time advances in 10 ms steps (100 Hz); every figure a test judges is on this simulated clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from autopilot.commander import COMMANDER_PARAMS, Commander
from autopilot.commander_api import Event
from autopilot.nav_state import EstimatorHealth, NavState
from autopilot.params import ParamRegistry
from autopilot.setpoint import Setpoint
from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.modes import FlightMode
from flightcore.rotation import quat_from_euler

pytestmark = pytest.mark.unit

DT_US = 10_000


class PointMassSim:
    """One commander flying a point mass. Knobs: mocap_ok, healthy, tilt_rad, battery_v,
    gcs_alive (1 Hz heartbeats), offboard (a Setpoint streamed at 20 Hz, or None)."""

    def __init__(
        self,
        params: dict[str, float] | None = None,
        seed: int = 0,
        start_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
        kp: float = 2.0,
        kd: float = 2.5,
        accel_max_mps2: float = 4.0,
    ) -> None:
        self.registry = ParamRegistry(COMMANDER_PARAMS)
        if params:
            self.registry.update(params)
        self.cmd = Commander(self.registry)
        self.rng = np.random.default_rng(seed)
        self.t_us = 0
        self.pos = np.array(start_ned_m, dtype=float)
        self.vel = np.zeros(3)
        self.yaw = 0.0
        self.kp, self.kd, self.accel_max = kp, kd, accel_max_mps2
        self.cells = round(self.registry["BAT_N_CELLS"])
        self.battery_v = 4.1 * self.cells  # a charged LiPo pack
        self.mocap_ok = True
        self._mocap_t_us = 0
        self.healthy = True
        self.tilt_rad = 0.0
        self.accel_ned_mps2 = np.zeros(3)  # what the estimate reports (an impact: large)
        self.gcs_alive = False
        self.offboard: Setpoint | None = None
        self.events: list[Event] = []
        self.reached: list[tuple[int, int]] = []  # (seq, t_us)
        self.setpoint: Setpoint = Setpoint(idle=True)
        self.trace: list[tuple[int, np.ndarray, FlightMode, bool]] = []
        self.setpoints: list[Setpoint] = []  # one per step, beside trace

    @property
    def t_s(self) -> float:
        return self.t_us * 1e-6

    def nav(self) -> NavState:
        if self.mocap_ok:
            self._mocap_t_us = self.t_us
        noise = self.rng.normal(0.0, 0.002, 3)
        health = EstimatorHealth(
            converged=True,
            healthy=self.healthy,
            mocap_age_s=(self.t_us - self._mocap_t_us) * 1e-6,
        )
        return NavState(
            t_us=self.t_us,
            pos_ned_m=self.pos + noise,
            vel_ned_mps=self.vel.copy(),
            q_ned_frd=quat_from_euler(self.tilt_rad, 0.0, self.yaw),
            euler_rad=np.array([self.tilt_rad, 0.0, self.yaw]),
            omega_frd_radps=np.zeros(3),
            accel_ned_mps2=self.accel_ned_mps2.copy(),
            pos_var_m2=np.full(3, 1e-4),
            vel_var_m2ps2=np.full(3, 1e-3),
            att_var_rad2=np.full(3, 1e-4),
            health=health,
        )

    def _move(self, sp: Setpoint, dt_s: float) -> None:
        if sp.idle:
            acc = np.array([0.0, 0.0, STANDARD_GRAVITY_MPS2]) - 3.0 * self.vel  # falls and settles
        elif sp.thrust_frac is not None:
            # Stick flight: tilt gives horizontal acceleration, thrust 0.5 hovers.
            roll, pitch = sp.roll_rad or 0.0, sp.pitch_rad or 0.0
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            a_fwd, a_right = (
                -STANDARD_GRAVITY_MPS2 * math.tan(pitch),
                STANDARD_GRAVITY_MPS2 * math.tan(roll),
            )
            acc = np.array(
                [a_fwd * c - a_right * s, a_fwd * s + a_right * c, (1 - 2 * sp.thrust_frac) * 5]
            )
        else:
            acc = np.zeros(3)
            vel_sp = np.zeros(3) if sp.vel_ned_mps is None else np.asarray(sp.vel_ned_mps)
            pos_sp = np.full(3, np.nan) if sp.pos_ned_m is None else np.asarray(sp.pos_ned_m)
            acc_sp = np.zeros(3) if sp.accel_ned_mps2 is None else np.asarray(sp.accel_ned_mps2)
            for axis in range(3):
                v_sp = 0.0 if math.isnan(vel_sp[axis]) else vel_sp[axis]
                acc[axis] = self.kd * (v_sp - self.vel[axis]) + acc_sp[axis]
                if not math.isnan(pos_sp[axis]):
                    acc[axis] += self.kp * (pos_sp[axis] - self.pos[axis])
        norm = float(np.linalg.norm(acc))
        if norm > self.accel_max:
            acc *= self.accel_max / norm
        self.vel += acc * dt_s
        self.pos += self.vel * dt_s
        if self.pos[2] > 0.0:  # the floor
            self.pos[2] = 0.0
            self.vel[2] = min(self.vel[2], 0.0)
            self.vel[:2] *= 0.5  # skids on the floor
        if sp.yaw_rad is not None and not sp.idle:
            err = (sp.yaw_rad - self.yaw + math.pi) % (2 * math.pi) - math.pi
            self.yaw += err * min(1.0, 5.0 * dt_s)
        elif sp.yaw_rate_radps is not None and not sp.idle:
            self.yaw += sp.yaw_rate_radps * dt_s

    def step(self) -> Setpoint:
        self.t_us += DT_US
        if self.gcs_alive and self.t_us % 1_000_000 == 0:
            self.cmd.gcs_heartbeat(self.t_us)
        if self.offboard is not None and self.t_us % 50_000 == 0:
            assert self.cmd.offboard_setpoint(self.t_us, self.offboard).accepted
        sp = self.cmd.step(self.nav(), self.battery_v)
        self.setpoint = sp
        self._move(sp, DT_US * 1e-6)
        self.events.extend(self.cmd.take_events())
        self.reached.extend((seq, self.t_us) for seq in self.cmd.take_reached())
        self.trace.append((self.t_us, self.pos.copy(), self.cmd.mode, self.cmd.armed))
        self.setpoints.append(sp)
        return sp

    def run(self, seconds: float, until: Callable[[], bool] | None = None) -> float:
        """Step for up to `seconds` of sim time, or until until() holds; returns seconds run."""
        start = self.t_us
        end = self.t_us + round(seconds * 1e6)
        while self.t_us < end:
            self.step()
            if until is not None and until():
                break
        return (self.t_us - start) * 1e-6

    def settle(self, seconds: float = 0.5) -> None:
        """Let the estimate exist before commanding anything."""
        self.run(seconds)

    def setpoint_speeds_mps(self, first: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal and vertical speed of the position setpoint between consecutive steps
        (steps without a finite position setpoint on both sides give 0)."""
        h, v = [], []
        for a, b in zip(self.setpoints[first:-1], self.setpoints[first + 1 :], strict=True):
            pa, pb = a.pos_ned_m, b.pos_ned_m
            if (
                pa is None
                or pb is None
                or not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb)))
            ):
                h.append(0.0)
                v.append(0.0)
                continue
            d = (np.asarray(pb) - np.asarray(pa)) / (DT_US * 1e-6)
            h.append(float(np.hypot(d[0], d[1])))
            v.append(float(abs(d[2])))
        return np.array(h), np.array(v)

    def alt_m(self) -> float:
        return -float(self.pos[2])

    def event_texts(self) -> list[str]:
        return [e.text for e in self.events]

    def first_event_t_s(self, text_part: str) -> float:
        for e in self.events:
            if text_part in e.text:
                return e.t_us * 1e-6
        raise AssertionError(f"no event containing {text_part!r} in {self.event_texts()}")

    def armed_and_hovering(self, alt_m: float = 1.5) -> None:
        """Arm on the floor, take off to alt_m and settle in HOLD."""
        self.settle()
        assert self.cmd.arm(self.t_us).accepted
        assert self.cmd.takeoff(self.t_us, alt_m).accepted
        self.run(20.0, until=lambda: self.cmd.mode is FlightMode.HOLD)
        assert self.cmd.mode is FlightMode.HOLD
        self.run(2.0)


def test_point_mass_tracks_a_position_setpoint() -> None:
    """The stand-in itself: a held position setpoint is reached and the floor holds."""
    sim = PointMassSim()
    sp = Setpoint(pos_ned_m=np.array([1.0, -1.0, -2.0]), vel_ned_mps=np.zeros(3))
    for _ in range(1000):
        sim._move(sp, 0.01)
    assert np.linalg.norm(sim.pos - [1.0, -1.0, -2.0]) < 0.01
    for _ in range(300):
        sim._move(Setpoint(idle=True), 0.01)
    assert sim.pos[2] == 0.0
