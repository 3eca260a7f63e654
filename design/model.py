"""The identified model: body-frame acceleration prediction (Abbeel, Ganapathi, Ng 2005).

What is learned is only the aerodynamic/rotor part of the body accelerations; gravity and the
velocity-cross-rate terms come from physics, and the state is integrated every step, changing
frames with the attitude:

    u' = r v - q w + g_x + A_u u + C_u d_pitch + K_u b_pitch + D_u
    v' = p w - r u + g_y + A_v v + C_v d_roll  + K_v b_roll  + D_v
    w' = q u - p v + g_z + A_w w + C_w d_coll  + D_w
    p' =                   B_p p + C_p d_roll  + K_p b_roll  + D_p
    q' =                   B_q q + C_q d_pitch + K_q b_pitch + D_q
    r' =                   B_r r + C_r d_yaw   + E_r d_coll + D_r

(u v w) body (FRD) velocity, (p q r) body rates, g_(x,y,z) gravity in body axes (from the
attitude), and d_* the four demands (collective - 1, yaw, servo_roll, servo_pitch) after a
first-order lag each: the rotor speeds and the disc follow their commands with time constants
(collective, yaw: the motors; cyclic: the swashplate/disc), learned as three time constants
tau_coll, tau_yaw, tau_cyc. The toy class flies with a stabiliser bar on the upper rotor: a
gyroscope that keeps its attitude in space and relaxes to the shaft, so relative to the body it
tilts by b' = -(p, q) - b / tau_bar and pulls the upper thrust (and the body) with it: two
hidden states b_roll, b_pitch (filters of the measured rates), coefficients K and one time
constant tau_bar (Abbeel's form has no hidden state; without this one the roll and pitch
accelerations of the toy cannot be predicted at all: the bar's moment dominates them). That is
23 linear coefficients and 4 time constants.

Everything works on batches: ModelState holds arrays with a leading batch axis, and
`AccelModel.step` advances all of them in one array program (the population simulator and the
multi-step fit both use it). SI units, arena NED, FRD, q_ned_frd [w, x, y, z].
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.signal import lfilter

from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import quat_to_rotmat

MODEL_FILE_FORMAT = "ultraswarm-identified-model"
MODEL_FILE_VERSION = 1

# Demand columns everywhere in design/: as autopilot.control.neural.DEMANDS.
DEMAND_NAMES = ("collective", "yaw", "servo_roll", "servo_pitch")
# Which lag each demand goes through.
LAG_OF_DEMAND = ("tau_coll", "tau_yaw", "tau_cyc", "tau_cyc")
LAG_NAMES = ("tau_coll", "tau_yaw", "tau_cyc", "tau_bar")

# Per acceleration channel: the regressors of its learned part, in coefficient order.
# "1" is the constant; lagged demands are d_coll (collective - 1), d_yaw, d_roll, d_pitch.
CHANNELS: dict[str, tuple[str, ...]] = {
    "u": ("u", "d_pitch", "b_pitch", "1"),
    "v": ("v", "d_roll", "b_roll", "1"),
    "w": ("w", "d_coll", "1"),
    "p": ("p", "d_roll", "b_roll", "1"),
    "q": ("q", "d_pitch", "b_pitch", "1"),
    "r": ("r", "d_yaw", "d_coll", "1"),
}
FEATURES = (
    "u", "v", "w", "p", "q", "r", "d_coll", "d_yaw", "d_roll", "d_pitch", "b_roll", "b_pitch", "1",
)  # fmt: skip
_HOVER_OFFSET = np.array([1.0, 0.0, 0.0, 0.0])
COEFF_NAMES = tuple(f"{ch}:{reg}" for ch, regs in CHANNELS.items() for reg in regs)
# Where each coefficient sits in the learned part's map (features x channels).
_COEFF_ROW = np.array([FEATURES.index(n.split(":")[1]) for n in COEFF_NAMES])
_COEFF_COL = np.array([list(CHANNELS).index(n.split(":")[0]) for n in COEFF_NAMES])


@dataclass
class ModelState:
    """A batch of model states: pos_ned_m (B, 3), vel_frd_mps (B, 3) body velocity,
    q_ned_frd (B, 4), omega_frd_radps (B, 3), lag (B, 4): the lagged demands (collective - 1,
    yaw, servo_roll, servo_pitch), bar (B, 2): the stabiliser bar's tilt relative to the body
    (roll, pitch; rad)."""

    pos_ned_m: np.ndarray
    vel_frd_mps: np.ndarray
    q_ned_frd: np.ndarray
    omega_frd_radps: np.ndarray
    lag: np.ndarray
    bar: np.ndarray
    r_ned_frd: np.ndarray = field(init=False)  # of q_ned_frd, kept in step with it by step()

    def __post_init__(self) -> None:
        self.r_ned_frd = quat_to_rotmat(self.q_ned_frd)

    @classmethod
    def hover(cls, n: int, pos_ned_m: np.ndarray | None = None, yaw_rad: Any = 0.0) -> ModelState:
        """n states at rest in hover trim (lag at hover demand), level, heading yaw_rad."""
        pos = np.zeros((n, 3)) if pos_ned_m is None else np.broadcast_to(pos_ned_m, (n, 3)).copy()
        yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (n,))
        q = np.zeros((n, 4))
        q[:, 0], q[:, 3] = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
        return cls(pos, np.zeros((n, 3)), q, np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 2)))

    def copy(self) -> ModelState:
        return ModelState(*(a.copy() for a in self.arrays()))

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (
            self.pos_ned_m, self.vel_frd_mps, self.q_ned_frd, self.omega_frd_radps, self.lag,
            self.bar,
        )  # fmt: skip

    @property
    def vel_ned_mps(self) -> np.ndarray:
        return (self.r_ned_frd @ self.vel_frd_mps[:, :, None])[:, :, 0]

    @property
    def euler_rad(self) -> np.ndarray:
        """ZYX roll, pitch, yaw (B, 3) from the rotation matrix."""
        r = self.r_ned_frd
        return np.stack(
            [
                np.arctan2(r[:, 2, 1], r[:, 2, 2]),
                np.arcsin(np.clip(-r[:, 2, 0], -1.0, 1.0)),
                np.arctan2(r[:, 1, 0], r[:, 0, 0]),
            ],
            axis=-1,
        )


def lag_gains(taus_s: np.ndarray, dt_s: float) -> np.ndarray:
    """Per-demand discrete first-order lag gains 1 - exp(-dt/tau) (1 where tau = 0)."""
    taus = np.asarray(taus_s, dtype=float)
    safe = np.where(taus > 0.0, taus, 1.0)
    return np.where(taus > 0.0, 1.0 - np.exp(-dt_s / safe), 1.0)


def lag_filter(demands: np.ndarray, taus_s: np.ndarray, dt_s: float) -> np.ndarray:
    """The lag states along a recorded demand series (T, 4), starting settled on the first
    sample; the same discretisation as AccelModel.step (state updated before it acts):
    y_k = (1 - a) y_{k-1} + a x_k, run as an IIR filter."""
    a = lag_gains(np.asarray(taus_s)[list(_lag_index())], dt_s)
    x = np.asarray(demands, dtype=float) - _HOVER_OFFSET
    out = np.empty_like(x)
    for j in range(x.shape[1]):
        zi = np.array([(1.0 - a[j]) * x[0, j]])  # settled: y_{-1} = x_0
        out[:, j] = lfilter([a[j]], [1.0, -(1.0 - a[j])], x[:, j], zi=zi)[0]
    return out


def bar_filter(omega_frd_radps: np.ndarray, tau_bar_s: float, dt_s: float) -> np.ndarray:
    """The bar states (T, 2) along recorded rates (T, 3), from rest: b_k is the state the model
    has at step k (made of the rates before k), as AccelModel.step integrates it."""
    om = np.asarray(omega_frd_radps, dtype=float)[:, :2]
    decay = 1.0 - dt_s / tau_bar_s
    return lfilter([0.0, -dt_s], [1.0, -decay], om, axis=0)


def _lag_index() -> tuple[int, ...]:
    return tuple(LAG_NAMES.index(n) for n in LAG_OF_DEMAND)


def _regressors(
    vel: np.ndarray, omega: np.ndarray, lag: np.ndarray, bar: np.ndarray
) -> dict[str, np.ndarray]:
    return {
        "u": vel[..., 0],
        "v": vel[..., 1],
        "w": vel[..., 2],
        "p": omega[..., 0],
        "q": omega[..., 1],
        "r": omega[..., 2],
        "d_coll": lag[..., 0],
        "d_yaw": lag[..., 1],
        "d_roll": lag[..., 2],
        "d_pitch": lag[..., 3],
        "b_roll": bar[..., 0],
        "b_pitch": bar[..., 1],
        "1": np.ones(vel.shape[:-1]),
    }


def regressor_matrix(
    channel: str, vel: np.ndarray, omega: np.ndarray, lag: np.ndarray, bar: np.ndarray
) -> np.ndarray:
    """The (T, n) regressor matrix of one channel's learned part."""
    reg = _regressors(vel, omega, lag, bar)
    return np.stack([reg[name] for name in CHANNELS[channel]], axis=-1)


@dataclass
class AccelModel:
    """coeffs: the 23 coefficients in COEFF_NAMES order; taus_s: LAG_NAMES' time constants."""

    coeffs: np.ndarray
    taus_s: np.ndarray
    airframe: str = "coax"
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.coeffs = np.asarray(self.coeffs, dtype=float)
        self.taus_s = np.asarray(self.taus_s, dtype=float)
        if self.coeffs.shape != (len(COEFF_NAMES),) or not np.all(np.isfinite(self.coeffs)):
            raise ValueError(f"coeffs must be {len(COEFF_NAMES)} finite numbers")
        ok = np.all((self.taus_s >= 0) & np.isfinite(self.taus_s)) and self.taus_s[3] > 0
        if self.taus_s.shape != (len(LAG_NAMES),) or not ok:
            raise ValueError(f"taus_s must be {len(LAG_NAMES)} finite time constants (tau_bar > 0)")
        self._split = self._channel_coeffs()
        # The learned part as one linear map: features (u v w p q r d_coll d_yaw d_roll d_pitch 1)
        # -> (f_x f_y f_z, alpha_p alpha_q alpha_r).
        self._matrix = self.batch_matrix(np.ones((1, len(COEFF_NAMES))))[0]
        self._gains: tuple[float, np.ndarray] | None = None

    def batch_matrix(self, coeff_scale: np.ndarray) -> np.ndarray:
        """The learned part's map (B, features, 6) with each flight's coefficients scaled by
        coeff_scale (B, n_coefficients): a family of helicopters around this one."""
        scale = np.asarray(coeff_scale, dtype=float)
        out = np.zeros((len(scale), len(FEATURES), 6))
        out[:, _COEFF_ROW, _COEFF_COL] = self.coeffs * scale
        return out

    def _channel_coeffs(self) -> dict[str, np.ndarray]:
        out, i = {}, 0
        for ch, regs in CHANNELS.items():
            out[ch] = self.coeffs[i : i + len(regs)]
            i += len(regs)
        return out

    def coefficient(self, name: str) -> float:
        return float(self.coeffs[COEFF_NAMES.index(name)])

    def learned_accel(
        self,
        vel: np.ndarray,
        omega: np.ndarray,
        lag: np.ndarray,
        bar: np.ndarray,
        matrix: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The learned parts (B, 3): specific force / mass in body axes, angular accel.
        matrix: per-flight maps (B, features, 6) from batch_matrix (None: this model's)."""
        feats = np.concatenate([vel, omega, lag, bar, np.ones((len(vel), 1))], axis=-1)
        m = self._matrix[None, :, :] if matrix is None else matrix
        # Row by row (not one BLAS product, whose blocking depends on the batch size), so a
        # flight's numbers do not depend on which batch it was flown in: chunked evaluation
        # (Ray) gives bit-identical results.
        acc = np.sum(feats[:, :, None] * m, axis=1)
        return acc[:, :3], acc[:, 3:]

    def _lag_gains(self, dt_s: float) -> np.ndarray:
        if self._gains is None or self._gains[0] != dt_s:
            self._gains = (dt_s, lag_gains(self.taus_s[list(_lag_index())], dt_s))
        return self._gains[1]

    def step(
        self, s: ModelState, demand: np.ndarray, dt_s: float, matrix: np.ndarray | None = None
    ) -> ModelState:
        """Advance every state of the batch by dt_s under demands (B, 4) (DEMAND_NAMES order),
        in place (matrix: per-flight coefficients, as learned_accel); returns s. Semi-implicit
        Euler: rates and velocities first, then attitude (exact rotation over dt) and position
        with the new values."""
        target = np.asarray(demand, dtype=float) - _HOVER_OFFSET
        s.lag += self._lag_gains(dt_s) * (target - s.lag)
        force, alpha = self.learned_accel(s.vel_frd_mps, s.omega_frd_radps, s.lag, s.bar, matrix)
        s.bar = s.bar * (1.0 - dt_s / self.taus_s[3]) - dt_s * s.omega_frd_radps[:, :2]
        g_body = STANDARD_GRAVITY_MPS2 * s.r_ned_frd[:, 2, :]  # R^T (0, 0, g)
        vel, om = s.vel_frd_mps, s.omega_frd_radps
        vdot = _cross(vel, om) + g_body + force  # -omega x v = v x omega
        s.omega_frd_radps = om + alpha * dt_s
        s.vel_frd_mps = vel + vdot * dt_s
        q = _quat_product(s.q_ned_frd, _quat_exp(s.omega_frd_radps * dt_s))
        s.q_ned_frd = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
        s.r_ned_frd = _rotmat(s.q_ned_frd)
        s.pos_ned_m = s.pos_ned_m + (s.r_ned_frd @ s.vel_frd_mps[:, :, None])[:, :, 0] * dt_s
        return s

    # -- the model file ------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "format": MODEL_FILE_FORMAT,
            "version": MODEL_FILE_VERSION,
            "kind": "abbeel2005-acceleration",
            "airframe": self.airframe,
            "demands": list(DEMAND_NAMES),
            "channels": {ch: list(regs) for ch, regs in CHANNELS.items()},
            "coefficients": dict(zip(COEFF_NAMES, self.coeffs.tolist(), strict=True)),
            "lags_s": dict(zip(LAG_NAMES, self.taus_s.tolist(), strict=True)),
            "provenance": self.provenance,
        }

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> AccelModel:
        if doc.get("format") != MODEL_FILE_FORMAT or doc.get("version") != MODEL_FILE_VERSION:
            raise ValueError(
                f"not a model file of version {MODEL_FILE_VERSION} "
                f"(format {doc.get('format')!r}, version {doc.get('version')!r})"
            )
        coeffs = doc["coefficients"]
        missing = [n for n in COEFF_NAMES if n not in coeffs]
        if missing:
            raise ValueError(f"model file lacks coefficients {missing}")
        return cls(
            np.array([coeffs[n] for n in COEFF_NAMES]),
            np.array([doc["lags_s"][n] for n in LAG_NAMES]),
            airframe=str(doc["airframe"]),
            provenance=dict(doc.get("provenance", {})),
        )

    def with_params(self, coeffs: np.ndarray, taus_s: np.ndarray) -> AccelModel:
        return replace(self, coeffs=coeffs, taus_s=taus_s)


# q (x) p = L(q) p with L(q)[i, j] = SIGN[i, j] * q[IDX[i, j]]: one gather, one product.
_L_IDX = np.array([[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0]])
_L_SIGN = np.array([[1, -1, -1, -1], [1, 1, -1, 1], [1, 1, 1, -1], [1, -1, 1, 1]], dtype=float)
# R_ned_frd of a unit quaternion is linear in its outer product q q^T.
_R_OF_QQ = np.zeros((16, 9))
for _i, _j, _terms in (
    (0, 0, ((0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 3, -1))),
    (0, 1, ((1, 2, 2), (0, 3, -2))),
    (0, 2, ((1, 3, 2), (0, 2, 2))),
    (1, 0, ((1, 2, 2), (0, 3, 2))),
    (1, 1, ((0, 0, 1), (1, 1, -1), (2, 2, 1), (3, 3, -1))),
    (1, 2, ((2, 3, 2), (0, 1, -2))),
    (2, 0, ((1, 3, 2), (0, 2, -2))),
    (2, 1, ((2, 3, 2), (0, 1, 2))),
    (2, 2, ((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, 1))),
):
    for _a, _b, _c in _terms:
        _R_OF_QQ[4 * _a + _b, 3 * _i + _j] += _c


def _quat_product(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """q (x) p for (B, 4) arrays (Hamilton, scalar first)."""
    return ((q[:, _L_IDX] * _L_SIGN) @ p[:, :, None])[:, :, 0]


def _rotmat(q: np.ndarray) -> np.ndarray:
    """R_ned_frd (B, 3, 3) of unit quaternions (B, 4): as autopilot.rotation.quat_to_rotmat."""
    qq = (q[:, :, None] * q[:, None, :]).reshape(len(q), 16)
    return (qq @ _R_OF_QQ).reshape(len(q), 3, 3)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for (B, 3) arrays (np.cross costs several times more on small batches)."""
    return a[:, [1, 2, 0]] * b[:, [2, 0, 1]] - a[:, [2, 0, 1]] * b[:, [1, 2, 0]]


def _quat_exp(rotvec: np.ndarray) -> np.ndarray:
    """Quaternions (B, 4) of rotation vectors (B, 3)."""
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 near zero
    k = np.where(angle > 1e-9, np.sin(half) / np.maximum(angle, 1e-12), 0.5)
    return np.concatenate([np.cos(half), rotvec * k], axis=-1)


def hover_coefficients() -> np.ndarray:
    """A physically plausible starting point (zero learned force except thrust ~ -g)."""
    c = np.zeros(len(COEFF_NAMES))
    c[COEFF_NAMES.index("w:1")] = -STANDARD_GRAVITY_MPS2
    c[COEFF_NAMES.index("w:d_coll")] = -STANDARD_GRAVITY_MPS2
    return c
