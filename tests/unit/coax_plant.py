"""A small pure-Python rigid-body coaxial helicopter for the controller unit tests.

Same physics as the JSBSim model's documented conventions (docs/reference.md,
sitl/aircraft/coax), in a few lines of numpy so that unit tests need no JSBSim:
- rotor speeds follow the commands (fraction of Omega_max = 320 rad/s) with first-order lags
  0.185 s (upper) / 0.115 s (lower); thrust k_T*Omega_air^2, drag torque k_M*Omega_air^2 with the
  air-relative speeds Omega_u + r, Omega_l - r (the coax's aerodynamic yaw damping);
- the lower rotor's tip-path plane follows the servos (15 deg full tilt) with a 0.08 s lag and
  lags the shaft when the body turns (rate damping); its thrust acts at the hub 0.103 m above
  the CG; the upper rotor's plane is the stabiliser bar, which keeps its inertial attitude and
  follows the shaft with a 1.6 s time constant, at 0.165 m;
- lower rotor drag torque +z FRD (nose right), upper -z;
- momentum-theory rotor ram drag and fuselage drag (C_d 1.05 on 0.02 m^2 per axis);
- rigid body with the CoaX mass and inertia, semi-implicit Euler at 500 Hz; no ground.

State in SI units, arena NED / FRD, quaternion [w, x, y, z] (FRD into NED).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.hal.frames import ActuatorFrame
from autopilot.nav_state import EstimatorHealth, NavState
from flightcore.constants import ISA_SEA_LEVEL_DENSITY_KGPM3, STANDARD_GRAVITY_MPS2
from flightcore.rotation import (
    quat_from_euler,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_to_euler,
    quat_to_rotmat,
)


@dataclass
class CoaxParams:
    mass_kg: float = 0.302
    inertia_kgm2: np.ndarray = field(
        default_factory=lambda: np.array([1.837e-3, 1.870e-3, 2.779e-4])
    )
    omega_max_radps: float = 320.0
    kt_upper: float = 2.26e-5
    kt_lower: float = 3.15e-5
    km_upper: float = 9.97e-7
    km_lower: float = 8.97e-7
    tau_upper_s: float = 0.185
    tau_lower_s: float = 0.115
    tau_tpp_lower_s: float = 0.08
    tau_flybar_s: float = 1.6
    max_tilt_rad: float = np.deg2rad(15.0)
    hub_upper_m: float = 0.165  # above the CG
    hub_lower_m: float = 0.103
    disc_area_m2: float = np.pi * 0.171**2
    drag_cd_area_m2: float = 1.05 * 0.02
    servo_roll_offset: float = 0.0  # trim error of the airframe, fraction of full tilt
    servo_pitch_offset: float = 0.0


class CoaxPlant:
    """One helicopter; step(act, dt_s) advances by dt_s in sub-steps of about substep_s."""

    substep_s = 2e-3  # well inside the fastest mode (flybar/body, ~10 rad/s; TPP lag 0.08 s)

    def __init__(
        self,
        params: CoaxParams | None = None,
        pos_ned_m: np.ndarray | tuple = (0.0, 0.0, -1.5),
        yaw_rad: float = 0.0,
        hover: bool = True,
    ) -> None:
        self.p = params or CoaxParams()
        self.pos = np.array(pos_ned_m, dtype=float)
        self.vel = np.zeros(3)
        self.q = quat_from_euler(0.0, 0.0, yaw_rad)
        self.omega = np.zeros(3)
        self.t_us = 0
        p = self.p
        if hover:
            # Rotor speeds of a level hover with zero yaw torque (solved from the thrust and
            # torque factors), so a test can start in the air.
            a = (
                p.mass_kg
                * STANDARD_GRAVITY_MPS2
                / (p.kt_lower + p.kt_upper * p.km_lower / p.km_upper)
            )
            self.omega_lower = float(np.sqrt(a))
            self.omega_upper = float(np.sqrt(a * p.km_lower / p.km_upper))
        else:
            self.omega_upper = self.omega_lower = 0.0
        self.tpp_lower = np.zeros(2)  # roll, pitch tilt of the lower tip-path plane (rad)
        self.flybar = np.zeros(2)  # roll, pitch tilt of the upper plane relative to the body

    def hover_commands(self) -> tuple[float, float]:
        """The motor commands of this plant's hover."""
        p = CoaxPlant(self.p)
        return p.omega_upper / self.p.omega_max_radps, p.omega_lower / self.p.omega_max_radps

    def step(self, act: ActuatorFrame, dt_s: float) -> None:
        n = max(1, round(dt_s / self.substep_s))
        h = dt_s / n
        c = act.clipped()
        on = 1.0 if c.armed else 0.0
        target_u = c.motor_upper * self.p.omega_max_radps * on
        target_l = c.motor_lower * self.p.omega_max_radps * on
        servo = np.array(
            [c.servo_roll + self.p.servo_roll_offset, c.servo_pitch + self.p.servo_pitch_offset]
        )
        tpp_target = np.clip(servo, -1.0, 1.0) * self.p.max_tilt_rad
        for _ in range(n):
            self._substep(h, target_u, target_l, tpp_target)
        self.t_us += round(dt_s * 1e6)

    def _substep(self, h: float, target_u: float, target_l: float, tpp_target: np.ndarray) -> None:
        p = self.p
        self.omega_upper += (target_u - self.omega_upper) * h / p.tau_upper_s
        self.omega_lower += (target_l - self.omega_lower) * h / p.tau_lower_s
        wx, wy, wz = self.omega
        # Both discs are tilts relative to the body that the body's rotation drives the other
        # way (a spinning disc keeps its plane): the lower one follows the swashplate with
        # 0.08 s, the upper one (stabiliser bar) relaxes to the shaft with 1.6 s; the yaw-rate
        # terms turn an existing bar tilt with the body.
        self.tpp_lower = (
            self.tpp_lower
            + (np.array([-wx, -wy]) - (self.tpp_lower - tpp_target) / p.tau_tpp_lower_s) * h
        )
        br, bp = self.flybar
        self.flybar = (
            self.flybar
            + np.array([-wx + wz * bp - br / p.tau_flybar_s, -wy - wz * br - bp / p.tau_flybar_s])
            * h
        )

        w_u_air = self.omega_upper + wz
        w_l_air = self.omega_lower - wz
        t_u = p.kt_upper * w_u_air * w_u_air
        t_l = p.kt_lower * w_l_air * w_l_air
        # Thrust along each tip-path-plane normal (-sin a_p cos a_r, sin a_r, -cos a_p cos a_r).
        br, bp = self.flybar
        lr, lp = self.tpp_lower
        fu = (
            -t_u * math.sin(bp) * math.cos(br),
            t_u * math.sin(br),
            -t_u * math.cos(bp) * math.cos(br),
        )
        fl = (
            -t_l * math.sin(lp) * math.cos(lr),
            t_l * math.sin(lr),
            -t_l * math.cos(lp) * math.cos(lr),
        )
        r_ned_frd = quat_to_rotmat(self.q)
        vb = r_ned_frd.T @ self.vel
        ram_k = -math.sqrt(0.5 * ISA_SEA_LEVEL_DENSITY_KGPM3 * p.disc_area_m2 * (t_u + t_l))
        ram_x, ram_y = ram_k * vb[0], ram_k * vb[1]
        drag_k = -0.5 * ISA_SEA_LEVEL_DENSITY_KGPM3 * p.drag_cd_area_m2
        force_body = np.array(
            [
                fu[0] + fl[0] + ram_x + drag_k * vb[0] * abs(vb[0]),
                fu[1] + fl[1] + ram_y + drag_k * vb[1] * abs(vb[1]),
                fu[2] + fl[2] + drag_k * vb[2] * abs(vb[2]),
            ]
        )
        # Moments of forces applied at (0, 0, -height) above the CG: M = (h*F_y, -h*F_x, 0).
        h_u, h_l = p.hub_upper_m, p.hub_lower_m
        h_ram = 0.5 * (h_u + h_l)
        ix, iy, iz = p.inertia_kgm2
        mx = h_u * fu[1] + h_l * fl[1] + h_ram * ram_y
        my = -(h_u * fu[0] + h_l * fl[0] + h_ram * ram_x)
        mz = p.km_lower * w_l_air * w_l_air - p.km_upper * w_u_air * w_u_air
        omega_dot = np.array(
            [
                (mx - (iz - iy) * wy * wz) / ix,
                (my - (ix - iz) * wz * wx) / iy,
                (mz - (iy - ix) * wx * wy) / iz,
            ]
        )
        accel_ned = r_ned_frd @ force_body / p.mass_kg
        accel_ned[2] += STANDARD_GRAVITY_MPS2
        self.specific_force_frd = force_body / p.mass_kg
        self.omega = self.omega + omega_dot * h
        self.vel = self.vel + accel_ned * h
        self.pos = self.pos + self.vel * h
        self.q = quat_normalize(quat_multiply(self.q, quat_from_rotvec(self.omega * h)))

    def nav_state(self) -> NavState:
        """Truth as the estimator would report it (perfect estimate)."""
        return NavState(
            t_us=self.t_us,
            pos_ned_m=self.pos.copy(),
            vel_ned_mps=self.vel.copy(),
            q_ned_frd=self.q.copy(),
            euler_rad=quat_to_euler(self.q),
            omega_frd_radps=self.omega.copy(),
            health=EstimatorHealth(converged=True, healthy=True, mocap_age_s=0.0),
        )
