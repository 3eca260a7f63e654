"""The learned-model simulator compiled with numba: a whole evaluation (every flight, every step:
observation, network, model step, episode score) in one call.

It computes what the numpy forms compute, flight by flight and in the same order of operations:
the observation of autopilot.control.neural.observe, the network of apply_network (on the block
matrices of network_weights, so the genome is unpacked by the vehicle's code), AccelModel.step
(design.model), Episode.step (design.tasks, eq. 1 / eq. 2) and learned_sim's freezing of lost
flights. The two agree to rounding; tests/unit/test_design_sim_kernel.py holds them together.
Each flight is flown on its own (nothing is summed across the batch), so a flight's numbers do
not depend on the batch it was flown in, as in the numpy form.

This module imports numba: import it through design.learned_sim, which falls back to the numpy
form without it. Compiled on first use and cached on disk beside this file (cache=True).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from autopilot.control.neural import COLLECTIVE_SPAN
from design.tasks import (
    D_W_M,
    K_ALT_PER_S,
    K_HEADING_MPS_PER_RAD,
    LOST_SPEED_MPS,
    LOST_TILT_RAD,
    VISIT_RADIUS_M,
)
from flightcore.constants import STANDARD_GRAVITY_MPS2

WAYPOINT, VELOCITY = 0, 1  # the task codes of fly()
_COS_LOST_TILT = math.cos(LOST_TILT_RAD)
_DBL_MAX = float(np.finfo(np.float64).max)


@njit(cache=True)
def _wrap_pi(angle: float) -> float:
    return np.remainder(angle + math.pi, 2.0 * math.pi) - math.pi  # numpy's, as observe


@njit(cache=True)
def _nan_max0(x: float) -> float:
    """np.maximum(x, 0.0): NaN propagates."""
    return x if (x > 0.0 or x != x) else 0.0


@njit(cache=True)
def network_one(w1, b1, w2, b2, obs, hidden, out):
    """apply_network for one observation (12,): w1 (4H, 12), b1 (4H,), w2 (4, 4H), b2 (4,)
    of network_weights; demands into out (4,), hidden (4H,) the scratch of the hidden layer."""
    n_units, n_obs = w1.shape
    for u in range(n_units):
        acc = 0.0
        for i in range(n_obs):
            acc += w1[u, i] * obs[i]
        hidden[u] = math.tanh(acc + b1[u])
    for o in range(4):
        acc = 0.0
        for u in range(n_units):
            acc += w2[o, u] * hidden[u]
        out[o] = math.tanh(acc + b2[o])
    out[0] = 1.0 + COLLECTIVE_SPAN * out[0]


@njit(cache=True)
def network_batch(w1, b1, w2, b2, obs):
    """apply_network on observations (P, K, 12) with weights (P, ...): demands (P, K, 4)."""
    pop, k = obs.shape[0], obs.shape[1]
    out = np.empty((pop, k, 4))
    hidden = np.empty(w1.shape[1])
    for p in range(pop):
        for j in range(k):
            network_one(w1[p], b1[p], w2[p], b2[p], obs[p, j], hidden, out[p, j])
    return out


@njit(cache=True)
def observe_one(task, euler, omega, vel_ned, pos, target, yaw_ref, r, obs):
    """autopilot.control.neural.observe for one flight: obs (12,) from the ZYX Euler angles,
    body rates, NED velocity, position, target (waypoint or commanded velocity), the heading
    held and the attitude's rotation matrix r (3, 3)."""
    obs[0] = euler[0]
    obs[1] = euler[1]
    obs[2] = _wrap_pi(euler[2] - yaw_ref)
    for i in range(3):
        obs[3 + i] = omega[i]
        obs[6 + i] = r[0, i] * vel_ned[0] + r[1, i] * vel_ned[1] + r[2, i] * vel_ned[2]
    if task == WAYPOINT:
        d0, d1, d2 = target[0] - pos[0], target[1] - pos[1], target[2] - pos[2]
        for i in range(3):
            obs[9 + i] = r[0, i] * d0 + r[1, i] * d1 + r[2, i] * d2
    else:
        obs[8] = vel_ned[2]
        d0, d1, d2 = target[0] - vel_ned[0], target[1] - vel_ned[1], target[2] - vel_ned[2]
        for i in range(2):
            obs[9 + i] = r[0, i] * d0 + r[1, i] * d1 + r[2, i] * d2
        obs[11] = target[2] - vel_ned[2]


@njit(cache=True)
def _euler_and_vel_ned(r, vel_frd, euler, vel_ned):
    """ModelState.euler_rad and .vel_ned_mps of one flight."""
    euler[0] = math.atan2(r[2, 1], r[2, 2])
    s = -r[2, 0]
    if s < -1.0:
        s = -1.0
    elif s > 1.0:
        s = 1.0
    euler[1] = math.asin(s)
    euler[2] = math.atan2(r[1, 0], r[0, 0])
    for i in range(3):
        vel_ned[i] = r[i, 0] * vel_frd[0] + r[i, 1] * vel_frd[1] + r[i, 2] * vel_frd[2]


@njit(cache=True)
def model_step(m, gains, bar_decay, dt_s, demand, pos, vel, q, r, om, lag, bar, feats, acc):
    """AccelModel.step for one flight, in place: m (13, 6) the learned map, gains (4,) the lag
    gains, bar_decay = 1 - dt/tau_bar; demand (4,) in DEMAND_NAMES order; feats (13,) and
    acc (6,) scratch."""
    lag[0] += gains[0] * ((demand[0] - 1.0) - lag[0])
    for i in range(1, 4):
        lag[i] += gains[i] * (demand[i] - lag[i])
    feats[0:3] = vel
    feats[3:6] = om
    feats[6:10] = lag
    feats[10:12] = bar
    feats[12] = 1.0
    acc[:] = 0.0
    for i in range(13):
        for j in range(6):
            acc[j] += feats[i] * m[i, j]
    b0 = bar[0] * bar_decay - dt_s * om[0]
    b1 = bar[1] * bar_decay - dt_s * om[1]
    bar[0], bar[1] = b0, b1
    g = STANDARD_GRAVITY_MPS2
    vdot0 = (vel[1] * om[2] - vel[2] * om[1]) + g * r[2, 0] + acc[0]
    vdot1 = (vel[2] * om[0] - vel[0] * om[2]) + g * r[2, 1] + acc[1]
    vdot2 = (vel[0] * om[1] - vel[1] * om[0]) + g * r[2, 2] + acc[2]
    for i in range(3):
        om[i] = om[i] + acc[3 + i] * dt_s
    vel[0] = vel[0] + vdot0 * dt_s
    vel[1] = vel[1] + vdot1 * dt_s
    vel[2] = vel[2] + vdot2 * dt_s
    # q (x) exp(omega dt)
    x, y, z = om[0] * dt_s, om[1] * dt_s, om[2] * dt_s
    angle = math.sqrt(x * x + y * y + z * z)
    half = 0.5 * angle
    k = math.sin(half) / max(angle, 1e-12) if angle > 1e-9 else 0.5
    pw, px, py, pz = math.cos(half), x * k, y * k, z * k
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    nw = qw * pw - qx * px - qy * py - qz * pz
    nx = qx * pw + qw * px - qz * py + qy * pz
    ny = qy * pw + qz * px + qw * py - qx * pz
    nz = qz * pw - qy * px + qx * py + qw * pz
    norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    qw, qx, qy, qz = nw / norm, nx / norm, ny / norm, nz / norm
    q[0], q[1], q[2], q[3] = qw, qx, qy, qz
    r[0, 0] = qw * qw + qx * qx - qy * qy - qz * qz
    r[0, 1] = 2.0 * (qx * qy) - 2.0 * (qw * qz)
    r[0, 2] = 2.0 * (qx * qz) + 2.0 * (qw * qy)
    r[1, 0] = 2.0 * (qx * qy) + 2.0 * (qw * qz)
    r[1, 1] = qw * qw - qx * qx + qy * qy - qz * qz
    r[1, 2] = 2.0 * (qy * qz) - 2.0 * (qw * qx)
    r[2, 0] = 2.0 * (qx * qz) - 2.0 * (qw * qy)
    r[2, 1] = 2.0 * (qy * qz) + 2.0 * (qw * qx)
    r[2, 2] = qw * qw - qx * qx - qy * qy + qz * qz
    for i in range(3):
        pos[i] = pos[i] + (r[i, 0] * vel[0] + r[i, 1] * vel[1] + r[i, 2] * vel[2]) * dt_s


@njit(cache=True)
def _unit_to(target, start, unit):
    """Episode._new_segments for one flight."""
    a0, a1, a2 = target[0] - start[0], target[1] - start[1], target[2] - start[2]
    length = max(math.sqrt(a0 * a0 + a1 * a1 + a2 * a2), 1e-9)
    unit[0], unit[1], unit[2] = a0 / length, a1 / length, a2 / length


@njit(cache=True)
def fly(
    task, heading_only, n_steps, dt_s, k_inst,
    w1, b1, w2, b2, matrices, gains, bar_decay,
    pos0, vel0, q0, r0, om0, lag0, bar0,
    yaw_ref, start_ned, waypoints, commands, lost_value,
    record, trace_pos, trace_vel, trace_target,
):  # fmt: skip
    """Fly B = P*K flights (flight b: genome b // K on instance b % K) for n_steps from the
    initial states (pos0 ... bar0, (B, ...)); returns the episode totals (B,) (Episode.total:
    fitness is total / n_steps). w1 ... b2: network_weights (P, ...); matrices (1 or B, 13, 6);
    waypoints (K, M, 3) (waypoint task), commands (K, N, 3) (velocity task); with record the
    traces (N, B, 3) are filled."""
    n_flights = pos0.shape[0]
    totals = np.zeros(n_flights)
    n_wps = waypoints.shape[1]
    pos, vel, q, r = np.empty(3), np.empty(3), np.empty(4), np.empty((3, 3))
    om, lag, bar = np.empty(3), np.empty(4), np.empty(2)
    euler, vel_ned, obs, demand = np.empty(3), np.empty(3), np.empty(12), np.empty(4)
    target, seg_start, unit = np.empty(3), np.empty(3), np.empty(3)
    hidden, feats, acc = np.empty(w1.shape[1]), np.empty(13), np.empty(6)
    for b in range(n_flights):
        p, inst = b // k_inst, b % k_inst
        m = matrices[b if matrices.shape[0] > 1 else 0]
        pos[:] = pos0[b]
        vel[:] = vel0[b]
        q[:] = q0[b]
        r[:, :] = r0[b]
        om[:] = om0[b]
        lag[:] = lag0[b]
        bar[:] = bar0[b]
        _euler_and_vel_ned(r, vel, euler, vel_ned)
        psi_ref = yaw_ref[b]
        lost = False
        total = 0.0
        visited = 0
        s_prev = 0.0
        if task == WAYPOINT:
            seg_start[:] = start_ned[inst]
            target[:] = waypoints[inst, 0]
            _unit_to(target, seg_start, unit)
        for t in range(n_steps):
            if task == VELOCITY:
                target[:] = commands[inst, t]
            observe_one(task, euler, om, vel_ned, pos, target, psi_ref, r, obs)
            network_one(w1[p], b1[p], w2[p], b2[p], obs, hidden, demand)
            model_step(m, gains, bar_decay, dt_s, demand, pos, vel, q, r, om, lag, bar, feats, acc)
            _euler_and_vel_ned(r, vel, euler, vel_ned)
            # Episode.step
            cos_tilt = math.cos(euler[0]) * math.cos(euler[1])
            speed2 = vel_ned[0] * vel_ned[0] + vel_ned[1] * vel_ned[1] + vel_ned[2] * vel_ned[2]
            ok = (
                cos_tilt >= _COS_LOST_TILT and speed2 <= LOST_SPEED_MPS**2 and math.isfinite(pos[0])
            )
            lost = lost or not ok
            psi_err = abs(_wrap_pi(euler[2] - psi_ref))
            if heading_only:
                reward = -K_HEADING_MPS_PER_RAD * psi_err
            elif task == WAYPOINT:
                rel0, rel1, rel2 = (
                    pos[0] - seg_start[0],
                    pos[1] - seg_start[1],
                    pos[2] - seg_start[2],
                )
                s = rel0 * unit[0] + rel1 * unit[1] + rel2 * unit[2]
                perp = math.sqrt(_nan_max0((rel0 * rel0 + rel1 * rel1 + rel2 * rel2) - s * s))
                w_h = 1.0 / (1.0 + (perp / D_W_M) ** 3)
                progress = w_h * (s - s_prev) / dt_s
                reward = (
                    progress
                    - K_ALT_PER_S * abs(pos[2] - target[2])
                    - K_HEADING_MPS_PER_RAD * psi_err
                )
                to0, to1, to2 = pos[0] - target[0], pos[1] - target[1], pos[2] - target[2]
                reached = (to0 * to0 + to1 * to1 + to2 * to2) <= VISIT_RADIUS_M**2
                if reached and not lost and visited < n_wps:
                    # The chain goes on from the waypoint just visited.
                    seg_start[:] = target
                    visited += 1
                    target[:] = waypoints[inst, min(visited, n_wps - 1)]
                    _unit_to(target, seg_start, unit)
                    s = (
                        (pos[0] - seg_start[0]) * unit[0]
                        + (pos[1] - seg_start[1]) * unit[1]
                        + (pos[2] - seg_start[2]) * unit[2]
                    )
                s_prev = s
            else:
                e0, e1, e2 = vel_ned[0] - target[0], vel_ned[1] - target[1], vel_ned[2] - target[2]
                reward = -(e0 * e0 + e1 * e1 + e2 * e2)
            total += lost_value if (lost or reward != reward) else reward
            if record:  # what Episode.target() says after the step
                if task == VELOCITY:
                    trace_target[t, b] = commands[inst, min(t + 1, n_steps - 1)]
                else:
                    trace_target[t, b] = target
                trace_pos[t, b] = pos
                trace_vel[t, b] = vel_ned
            if lost:  # learned_sim._freeze: kept finite, masked in the score
                vel[:] = 0.0
                om[:] = 0.0
                lag[:] = 0.0
                bar[:] = 0.0
                for i in range(3):
                    if pos[i] != pos[i]:
                        pos[i] = 0.0
                    elif pos[i] == math.inf:
                        pos[i] = _DBL_MAX
                    elif pos[i] == -math.inf:
                        pos[i] = -_DBL_MAX
                q[0], q[1], q[2], q[3] = 1.0, 0.0, 0.0, 0.0
                r[:, :] = 0.0
                r[0, 0], r[1, 1], r[2, 2] = 1.0, 1.0, 1.0
        totals[b] = total
    return totals
